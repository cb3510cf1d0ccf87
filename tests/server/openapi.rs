//! `api/openapi.yaml` and the router agree: the same (method, path) pairs, no more, no less;
//! and the app answers every documented route (no 404 from the router for any of them).

use std::collections::BTreeSet;
use std::path::Path;

use axum::body::Body;
use axum::http::Request;
use tower::ServiceExt;

const METHODS: [&str; 8] = [
    "get", "put", "post", "delete", "options", "head", "patch", "trace",
];

fn spec() -> serde_yaml::Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("api/openapi.yaml");
    let text = std::fs::read_to_string(&path).expect("api/openapi.yaml is readable");
    serde_yaml::from_str(&text).expect("api/openapi.yaml is YAML")
}

fn documented() -> BTreeSet<(String, String)> {
    let spec = spec();
    assert_eq!(spec["openapi"].as_str(), Some("3.1.0"));
    let paths = spec["paths"].as_mapping().expect("paths is a mapping");
    let mut routes = BTreeSet::new();
    for (path, item) in paths {
        let path = path.as_str().expect("a path is a string");
        let item = item.as_mapping().expect("a path item is a mapping");
        for (key, operation) in item {
            let key = key.as_str().unwrap_or_default();
            if METHODS.contains(&key) {
                assert!(
                    operation["operationId"].is_string(),
                    "{key} {path} has no operationId"
                );
                assert!(
                    operation["responses"].is_mapping(),
                    "{key} {path} has no responses"
                );
                routes.insert((key.to_uppercase(), path.to_string()));
            }
        }
    }
    routes
}

#[test]
fn the_spec_and_the_router_list_the_same_routes() {
    let served: BTreeSet<(String, String)> = jetsph::server::route_table()
        .into_iter()
        .map(|(method, path)| (method.to_string(), path.to_string()))
        .collect();
    let documented = documented();
    let undocumented: Vec<_> = served.difference(&documented).collect();
    let unserved: Vec<_> = documented.difference(&served).collect();
    assert!(
        undocumented.is_empty(),
        "served but not in api/openapi.yaml: {undocumented:?}"
    );
    assert!(
        unserved.is_empty(),
        "in api/openapi.yaml but not served: {unserved:?}"
    );
}

/// The route table is what the router serves: every documented route reaches a handler
/// (whatever it answers, it is not the router's `route_not_found` or `method_not_allowed`).
#[tokio::test]
async fn every_documented_route_reaches_a_handler() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let settings = jetsph::server::Settings::for_data_dir(dir.path());
    let store = jetsph::server::Store::open(&settings.database)
        .await
        .expect("the database opens");
    let objects = jetsph::server::objects::Objects::open(&settings.store, &settings.data_dir)
        .expect("the local store opens");
    let app = jetsph::server::app(jetsph::server::AppState::new(store, objects, settings));
    for (method, path) in documented() {
        let uri = path.replace("{id}", "no-such-id").replace("{index}", "0");
        let request = Request::builder()
            .method(method.as_str())
            .uri(&uri)
            .body(Body::from("{}"))
            .expect("a request");
        let response = app.clone().oneshot(request).await.expect("a response");
        let status = response.status().as_u16();
        let body = axum::body::to_bytes(response.into_body(), 1 << 20)
            .await
            .expect("a body");
        let text = String::from_utf8_lossy(&body);
        assert!(
            !text.contains("route_not_found") && !text.contains("method_not_allowed"),
            "{method} {uri} did not reach a handler: {status} {text}"
        );
    }
}

/// The spec documents each route's security as the route table enforces it: public routes
/// need nothing (`security: []`), every other route documents its 401, and every route that
/// needs a scope documents its 403. Every route documents the request deadline's 503.
#[test]
fn the_spec_documents_each_routes_security() {
    use jetsph::server::services::access::Access;
    let spec = spec();
    assert!(spec["components"]["securitySchemes"]["bearerAuth"].is_mapping());
    assert!(
        spec["security"].is_sequence(),
        "no global security requirement"
    );
    for (method, path, access) in jetsph::server::access_table() {
        let documented = jetsph::server::routes()
            .into_iter()
            .find(|r| r.path == path && r.method == method)
            .map(|r| r.documented)
            .unwrap_or_default();
        for doc_path in documented {
            let operation = &spec["paths"][doc_path][method.as_str().to_lowercase()];
            let responses = operation["responses"]
                .as_mapping()
                .unwrap_or_else(|| panic!("{method} {doc_path} is not documented"));
            let has = |code: &str| responses.contains_key(serde_yaml::Value::from(code));
            assert!(
                has("503"),
                "{method} {doc_path} documents no 503 (request_timeout can answer any route)"
            );
            let security = &operation["security"];
            match access {
                Access::Public => assert_eq!(
                    security.as_sequence().map(Vec::len),
                    Some(0),
                    "{method} {doc_path} is public: `security: []`"
                ),
                _ => {
                    assert!(
                        security.is_null() || security.as_sequence().is_some_and(|s| !s.is_empty()),
                        "{method} {doc_path} needs a credential"
                    );
                    assert!(has("401"), "{method} {doc_path} documents no 401");
                }
            }
            if matches!(access, Access::Scope(_)) {
                assert!(has("403"), "{method} {doc_path} documents no 403");
            }
        }
    }
}
