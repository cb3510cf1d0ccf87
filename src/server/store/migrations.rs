//! The migrations in `migrations/sqlite` and `migrations/postgres`, embedded in the binary so
//! that a server needs no files beside it, and applied at start-up. The two sets have the same
//! versions and describe the same schema, each in its database's types.

use std::borrow::Cow;
use std::future::Future;
use std::pin::Pin;

use sqlx::migrate::{Migration, MigrationSource, MigrationType, Migrator};
use sqlx::{PgPool, SqlitePool};

type Set = &'static [(i64, &'static str, &'static str)];

/// This is what `sqlx::migrate!("./migrations/sqlite")` generates, written out because that
/// macro needs sqlx's `macros` feature, which would compile a second copy of SQLite into the
/// build; `embedded_migrations_match_their_folders` keeps these lists equal to the folders.
const SQLITE: Set = &[
    (
        1,
        "initial",
        include_str!("../../../migrations/sqlite/0001_initial.sql"),
    ),
    (
        2,
        "sweeps",
        include_str!("../../../migrations/sqlite/0002_sweeps.sql"),
    ),
    (
        3,
        "studies",
        include_str!("../../../migrations/sqlite/0003_studies.sql"),
    ),
    (
        4,
        "tenancy",
        include_str!("../../../migrations/sqlite/0004_tenancy.sql"),
    ),
    (
        5,
        "claim indexes",
        include_str!("../../../migrations/sqlite/0005_claim_indexes.sql"),
    ),
];

const POSTGRES: Set = &[
    (
        1,
        "initial",
        include_str!("../../../migrations/postgres/0001_initial.sql"),
    ),
    (
        2,
        "sweeps",
        include_str!("../../../migrations/postgres/0002_sweeps.sql"),
    ),
    (
        3,
        "studies",
        include_str!("../../../migrations/postgres/0003_studies.sql"),
    ),
    (
        4,
        "tenancy",
        include_str!("../../../migrations/postgres/0004_tenancy.sql"),
    ),
    (
        5,
        "claim indexes",
        include_str!("../../../migrations/postgres/0005_claim_indexes.sql"),
    ),
];

/// How many migrations there are (the same on both databases).
#[cfg(test)]
pub(super) const COUNT: usize = SQLITE.len();

#[derive(Debug)]
struct Embedded(Set);

type BoxedResolve =
    Pin<Box<dyn Future<Output = Result<Vec<Migration>, sqlx::error::BoxDynError>> + Send>>;

impl MigrationSource<'static> for Embedded {
    fn resolve(self) -> BoxedResolve {
        let set = self.0;
        Box::pin(async move {
            Ok(set
                .iter()
                .map(|&(version, description, sql)| {
                    Migration::new(
                        version,
                        Cow::Borrowed(description),
                        MigrationType::Simple,
                        Cow::Borrowed(sql),
                        false,
                    )
                })
                .collect())
        })
    }
}

async fn migrator(set: Set) -> Result<Migrator, sqlx::Error> {
    Migrator::new(Embedded(set))
        .await
        .map_err(|e| sqlx::Error::Migrate(Box::new(e)))
}

/// Applies the migrations the database does not have yet (and checks the checksums of those
/// it has).
pub(super) async fn run_sqlite(pool: &SqlitePool) -> Result<(), sqlx::Error> {
    migrator(SQLITE)
        .await?
        .run(pool)
        .await
        .map_err(|e| sqlx::Error::Migrate(Box::new(e)))
}

/// The same on PostgreSQL, under sqlx's advisory lock: nodes starting together take turns.
pub(super) async fn run_postgres(pool: &PgPool) -> Result<(), sqlx::Error> {
    migrator(POSTGRES)
        .await?
        .run(pool)
        .await
        .map_err(|e| sqlx::Error::Migrate(Box::new(e)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The migrations in `migrations/{folder}`, as sqlx would name them
    /// (`<version>_<description>.sql`).
    fn on_disk(folder: &str) -> Vec<(i64, String, String)> {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("migrations")
            .join(folder);
        let mut found = Vec::new();
        for entry in std::fs::read_dir(&dir).expect("the migrations folder is readable") {
            let path = entry.expect("a directory entry").path();
            let name = path
                .file_name()
                .and_then(|n| n.to_str())
                .unwrap_or_default()
                .to_string();
            let Some(stem) = name.strip_suffix(".sql") else {
                continue;
            };
            let (version, description) = stem
                .split_once('_')
                .expect("name is VERSION_DESCRIPTION.sql");
            let version: i64 = version.parse().expect("the version is a number");
            let sql = std::fs::read_to_string(&path).expect("the migration is readable");
            found.push((version, description.replace('_', " "), sql));
        }
        found.sort_by_key(|m| m.0);
        found
    }

    fn embedded(set: Set) -> Vec<(i64, String, String)> {
        set.iter()
            .map(|&(v, d, sql)| (v, d.to_string(), sql.to_string()))
            .collect()
    }

    /// Each embedded set lists exactly the files of its folder, with their contents.
    #[test]
    fn embedded_migrations_match_their_folders() {
        assert_eq!(embedded(SQLITE), on_disk("sqlite"));
        assert_eq!(embedded(POSTGRES), on_disk("postgres"));
    }

    /// Both databases are at the same versions with the same descriptions.
    #[test]
    fn both_databases_have_the_same_versions() {
        let versions = |set: Set| set.iter().map(|&(v, d, _)| (v, d)).collect::<Vec<_>>();
        assert_eq!(versions(SQLITE), versions(POSTGRES));
    }
}
