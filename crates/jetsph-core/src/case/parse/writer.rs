//! The writer: a `Case` back in the input format, every default written out, so that a run's
//! record says exactly what it ran and parses back to the same `Case`.

use serde_json::{json, Value};

use super::super::{BlockShape, Case, FluidBlock, Gauge, GaugeKind, Inlet, Wall};
use super::{
    name_of, BlockType, GaugeType, WallType, BLOCK_TYPES, GAUGE_TYPES, INTEGRATORS, KERNELS,
    WALL_TYPES,
};

pub(in crate::case) fn case_to_value(case: &Case) -> Value {
    json!({
        "name": case.name,
        "description": case.description,
        "dimensions": case.dimensions,
        "fluid": {
            "density": case.fluid.density,
            "sound_speed": case.fluid.sound_speed,
            "eos_exponent": case.fluid.eos_exponent,
            "kinematic_viscosity": case.fluid.kinematic_viscosity,
            "surface_tension": case.fluid.surface_tension,
        },
        "gravity": case.gravity,
        "particle_spacing": case.particle_spacing,
        "smoothing_ratio": case.smoothing_ratio,
        "kernel": name_of(KERNELS, case.kernel),
        "artificial_viscosity": {
            "alpha": case.artificial_viscosity.alpha,
            "beta": case.artificial_viscosity.beta,
            "eta": case.artificial_viscosity.eta,
        },
        "density_diffusion": case.density_diffusion.as_ref().map(|d| json!({ "delta": d.delta })),
        "boundary": {
            "model": case.boundary.model,
            "strength": case.boundary.strength,
            "p1": case.boundary.p1,
            "p2": case.boundary.p2,
            "r0": case.boundary.r0,
        },
        "walls": case.walls.iter().map(wall_to_value).collect::<Vec<_>>(),
        "fluid_blocks": case.fluid_blocks.iter().map(block_to_value).collect::<Vec<_>>(),
        "inlets": case.inlets.iter().map(|i| inlet_to_value(i, case.dimensions)).collect::<Vec<_>>(),
        "domain": {
            "min": case.domain.min,
            "max": case.domain.max,
            "periodic": case.domain.periodic,
        },
        "time": {
            "end": case.time.end,
            "output_interval": case.time.output_interval,
            "sample_interval": case.time.sample_interval,
            "integrator": name_of(INTEGRATORS, case.time.integrator),
            "cfl": case.time.cfl,
            "tolerance": case.time.tolerance,
        },
        "gauges": case.gauges.iter().map(gauge_to_value).collect::<Vec<_>>(),
    })
}

fn wall_to_value(wall: &Wall) -> Value {
    match wall {
        Wall::Plane {
            point,
            normal,
            velocity,
            no_slip,
            contact_angle_deg,
        } => json!({
            "type": name_of(WALL_TYPES, WallType::Plane),
            "point": point,
            "normal": normal,
            "velocity": velocity,
            "no_slip": no_slip,
            "contact_angle_deg": contact_angle_deg,
        }),
        Wall::Box {
            min,
            max,
            contact_angle_deg,
        } => json!({
            "type": name_of(WALL_TYPES, WallType::Box),
            "min": min,
            "max": max,
            "contact_angle_deg": contact_angle_deg,
        }),
    }
}

fn block_to_value(block: &FluidBlock) -> Value {
    let mut value = match &block.shape {
        BlockShape::Box { min, max } => json!({
            "type": name_of(BLOCK_TYPES, BlockType::Box),
            "min": min,
            "max": max,
        }),
        BlockShape::Ball { center, radius } => json!({
            "type": name_of(BLOCK_TYPES, BlockType::Ball),
            "center": center,
            "radius": radius,
        }),
    };
    if let Value::Object(map) = &mut value {
        map.insert("velocity".into(), json!(block.velocity));
        map.insert("velocity_gradient".into(), json!(block.velocity_gradient));
    }
    value
}

fn inlet_to_value(inlet: &Inlet, dimensions: usize) -> Value {
    let size_name = if dimensions == 2 { "width" } else { "diameter" };
    let mut value = json!({
        "center": inlet.center,
        "direction": inlet.direction,
        "speed": inlet.speed,
        "start_time": inlet.start_time,
    });
    if let Value::Object(map) = &mut value {
        map.insert(size_name.into(), json!(inlet.size));
    }
    value
}

fn gauge_to_value(gauge: &Gauge) -> Value {
    let tag = |t| name_of(GAUGE_TYPES, t);
    let mut value = match &gauge.kind {
        GaugeKind::Pressure { point } => {
            json!({ "type": tag(GaugeType::Pressure), "point": point })
        }
        GaugeKind::Velocity { point } => {
            json!({ "type": tag(GaugeType::Velocity), "point": point })
        }
        GaugeKind::Extent {
            direction,
            region_min,
            region_max,
        } => json!({
            "type": tag(GaugeType::Extent),
            "direction": direction,
            "region": { "min": region_min, "max": region_max },
        }),
        GaugeKind::Flow {
            center,
            normal,
            size,
        } => json!({
            "type": tag(GaugeType::Flow),
            "center": center,
            "normal": normal,
            "size": size,
        }),
        GaugeKind::WallForce { wall } => json!({ "type": tag(GaugeType::WallForce), "wall": wall }),
        GaugeKind::FountainHeight { wall, inlet, band } => json!({
            "type": tag(GaugeType::FountainHeight),
            "wall": wall,
            "inlet": inlet,
            "band": band,
        }),
        GaugeKind::SpreadWidth { wall, inlet, band } => json!({
            "type": tag(GaugeType::SpreadWidth),
            "wall": wall,
            "inlet": inlet,
            "band": band,
        }),
        GaugeKind::MaxSpeed { region } => json!({
            "type": tag(GaugeType::MaxSpeed),
            "region": region.as_ref().map(|(min, max)| json!({ "min": min, "max": max })),
        }),
    };
    if let Value::Object(map) = &mut value {
        map.insert("name".into(), json!(gauge.name));
    }
    value
}
