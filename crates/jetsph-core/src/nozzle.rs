//! Nozzle inflow, as the seed paper feeds its jets: particles enter with a uniform velocity
//! profile, one lattice layer each time the previous layer has moved one spacing dx.
//!
//! The nozzle is a short buffer upstream of the exit plane (through `center`, normal to
//! `direction`), one kernel support long, filled with layers of particles that move at the jet
//! velocity whatever the flow does. They give the fluid leaving the exit full kernel support
//! behind it, as the fluid in a real nozzle does; a buffer particle that crosses the exit
//! becomes fluid. A new layer enters at the upstream end when the newest one has moved dx.

use crate::case::Inlet;
use crate::lennard_jones::to_vector;
use crate::particles::{IdsExhausted, NozzleIndex, Particles, Role};
use crate::vector::Vector;

#[derive(Clone, Debug)]
pub struct Nozzle<const D: usize> {
    pub index: NozzleIndex,
    pub center: Vector<D>,
    pub direction: Vector<D>,
    pub speed: f64,
    pub start_time: f64,
    /// Offsets of one layer's particles in the exit plane, m.
    layer: Vec<Vector<D>>,
    /// Layers the buffer holds.
    layers: usize,
    spacing: f64,
    /// Coordinate along `direction`, from the exit plane, of the newest (most upstream)
    /// layer; `None` until the nozzle starts.
    newest: Option<f64>,
}

impl<const D: usize> Nozzle<D> {
    /// Nozzle `index` (below `NozzleIndex::COUNT`, as a validated case's inlets are).
    pub fn new(index: usize, inlet: &Inlet, spacing: f64, support_radius: f64) -> Self {
        let center = to_vector::<D>(&inlet.center);
        let direction = to_vector::<D>(&inlet.direction)
            .normalized()
            .unwrap_or(Vector::unit(0));
        Self {
            index: NozzleIndex::new(index).expect("at most NozzleIndex::COUNT nozzles"),
            center,
            direction,
            speed: inlet.speed,
            start_time: inlet.start_time,
            layer: layer_offsets(direction, inlet.size, spacing),
            layers: buffer_layers(support_radius, spacing),
            spacing,
            newest: None,
        }
    }

    pub fn velocity(&self) -> Vector<D> {
        self.direction * self.speed
    }

    pub fn particles_per_layer(&self) -> usize {
        self.layer.len()
    }

    /// Upstream end of the buffer: the farthest a nozzle particle sits behind the exit, m.
    pub fn buffer_length(&self) -> f64 {
        self.layers as f64 * self.spacing
    }

    /// Coordinate of `x` along the jet, from the exit plane.
    #[inline]
    pub fn axial(&self, x: Vector<D>) -> f64 {
        (x - self.center).dot(self.direction)
    }

    /// Called after every step (and once at t = 0): starts the nozzle at its start time, then
    /// adds a layer each time the newest has moved dx. Returns the particles added; fails,
    /// adding nothing more, when a layer's ids would pass the last one.
    pub fn feed(
        &mut self,
        particles: &mut Particles<D>,
        time: f64,
        rest_density: f64,
        next_id: &mut u32,
    ) -> Result<u64, IdsExhausted> {
        let mut added = 0;
        let velocity = self.velocity();
        match self.newest {
            None => {
                if time + 1e-12 < self.start_time {
                    return Ok(0);
                }
                // Fill the buffer: layers at -dx/2, -3dx/2, ... behind the exit.
                for k in 0..self.layers {
                    let s = -(k as f64 + 0.5) * self.spacing;
                    added += self.add_layer(particles, s, velocity, rest_density, next_id)?;
                }
                self.newest = Some(-(self.layers as f64 - 0.5) * self.spacing);
            }
            Some(_) => {
                let spawn = -(self.layers as f64 - 0.5) * self.spacing;
                // The newest layer has moved at the jet speed since the last call.
                while let Some(newest) = self.newest {
                    if newest < spawn + self.spacing - 1e-9 * self.spacing {
                        break;
                    }
                    let s = newest - self.spacing;
                    added += self.add_layer(particles, s, velocity, rest_density, next_id)?;
                    self.newest = Some(s);
                }
            }
        }
        Ok(added)
    }

    /// Moves the record of the newest layer on by `dt` (the particles themselves are moved by
    /// the integrator at the nozzle velocity).
    pub fn advance(&mut self, dt: f64) {
        if let Some(s) = self.newest.as_mut() {
            *s += self.speed * dt;
        }
    }

    fn add_layer(
        &self,
        particles: &mut Particles<D>,
        s: f64,
        velocity: Vector<D>,
        rest_density: f64,
        next_id: &mut u32,
    ) -> Result<u64, IdsExhausted> {
        // The layer's ids are next_id.. up to the new next_id, all or none of them.
        let first = *next_id;
        *next_id = u32::try_from(self.layer.len())
            .ok()
            .and_then(|n| first.checked_add(n))
            .ok_or(IdsExhausted)?;
        // The layer first: zip then never asks the range for an id past the last.
        for (&offset, id) in self.layer.iter().zip(first..) {
            let x = self.center + self.direction * s + offset;
            particles.push(x, velocity, rest_density, Role::Nozzle(self.index), id);
        }
        Ok(self.layer.len() as u64)
    }
}

/// Particles in one layer of a nozzle of `size` (width in 2D, diameter in 3D) at `spacing`:
/// round(w / dx) in 2D, round(pi d^2 / 4 / dx^2) in 3D, at least 1. The feed and the particle
/// estimate both count with it.
pub fn particles_per_layer(dimensions: usize, size: f64, spacing: f64) -> usize {
    let per_layer = if dimensions == 2 {
        size / spacing
    } else {
        std::f64::consts::PI * 0.25 * size * size / (spacing * spacing)
    };
    (per_layer.round() as usize).max(1)
}

/// Layers a nozzle's buffer holds: one kernel support behind the exit, ceil(support / dx).
pub fn buffer_layers(support_radius: f64, spacing: f64) -> usize {
    (support_radius / spacing).ceil() as usize
}

/// One layer's particles: a line of round(width / dx) particles in 2D; in 3D the
/// round(pi d^2 / 4 / dx^2) nodes of a square lattice of spacing dx nearest the nozzle's centre,
/// so that a layer carries the nozzle's area to within one particle (the nodes that merely fall
/// inside the disc would carry 7% too much at 5 across, 13% at 6).
fn layer_offsets<const D: usize>(direction: Vector<D>, size: f64, spacing: f64) -> Vec<Vector<D>> {
    let basis = perpendicular_basis(direction);
    let across = particles_per_layer(2, size, spacing);
    let first = -0.5 * (across as f64 - 1.0) * spacing;
    let mut offsets = Vec::new();
    if D == 2 {
        for a in 0..across {
            offsets.push(basis[0] * (first + a as f64 * spacing));
        }
    } else {
        let wanted = particles_per_layer(3, size, spacing);
        // Candidates: the lattice a node beyond the nozzle on each side, nearest first; ties in
        // radius are broken by angle so that the layer stays symmetric and the choice is exact.
        let mut nodes: Vec<(f64, f64, f64, f64)> = Vec::new();
        for a in 0..across + 2 {
            for b in 0..across + 2 {
                let u = first + (a as f64 - 1.0) * spacing;
                let v = first + (b as f64 - 1.0) * spacing;
                nodes.push(((u * u + v * v) / (spacing * spacing), v.atan2(u), u, v));
            }
        }
        nodes.sort_by(|x, y| {
            let radius = (x.0 * 1e9).round().total_cmp(&(y.0 * 1e9).round());
            radius.then(x.1.total_cmp(&y.1))
        });
        for &(_, _, u, v) in nodes.iter().take(wanted) {
            offsets.push(basis[0] * u + basis[1] * v);
        }
    }
    offsets
}

/// D - 1 unit vectors perpendicular to `direction` and to each other.
fn perpendicular_basis<const D: usize>(direction: Vector<D>) -> Vec<Vector<D>> {
    let mut basis: Vec<Vector<D>> = Vec::new();
    for axis in 0..D {
        let mut candidate = Vector::unit(axis);
        candidate -= direction * candidate.dot(direction);
        for b in &basis {
            candidate -= *b * candidate.dot(*b);
        }
        if let Some(unit) = candidate.normalized() {
            if candidate.norm() > 1e-6 {
                basis.push(unit);
            }
        }
        if basis.len() == D - 1 {
            break;
        }
    }
    basis
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inlet(dimensions: usize) -> Inlet {
        let mut direction = vec![0.0; dimensions];
        direction[0] = 0.6;
        direction[1] = 0.8;
        Inlet {
            center: vec![0.0; dimensions],
            direction,
            size: 0.01,
            speed: 2.0,
            start_time: 0.0,
        }
    }

    #[test]
    fn layers_are_uniform_and_perpendicular() {
        let nozzle = Nozzle::<2>::new(0, &inlet(2), 0.001, 0.0026);
        assert_eq!(nozzle.particles_per_layer(), 10);
        assert_eq!(nozzle.layers, 3);
        for o in &nozzle.layer {
            assert!(o.dot(nozzle.direction).abs() < 1e-15);
        }
        // A round nozzle's layer carries its area to within one particle, at any resolution.
        for across in [3.0, 4.0, 5.0, 6.0, 7.5, 10.0] {
            let dx = 0.01 / across;
            let round = Nozzle::<3>::new(0, &inlet(3), dx, 2.6 * dx);
            let area = round.particles_per_layer() as f64 * dx * dx;
            let nominal = std::f64::consts::PI * 0.25e-4;
            assert!(
                (area - nominal).abs() <= 0.5 * dx * dx,
                "{across} across: {area} m^2"
            );
            // and stays centred on the nozzle's axis.
            let centre = round.layer.iter().fold(Vector::<3>::zero(), |s, &o| s + o)
                / round.layer.len() as f64;
            assert!(
                centre.norm() < 0.3 * dx,
                "{across} across: centre {centre:?}"
            );
        }
    }

    #[test]
    fn feeds_one_layer_per_spacing_travelled() {
        let mut nozzle = Nozzle::<2>::new(0, &inlet(2), 0.001, 0.0026);
        let mut particles = Particles::default();
        let mut id = 0;
        assert_eq!(nozzle.feed(&mut particles, 0.0, 1000.0, &mut id), Ok(30));
        // 2 m/s for 1.6 ms: 3.2 mm, so three more layers.
        let dt = 1e-4;
        let mut added = 0;
        for _ in 0..16 {
            nozzle.advance(dt);
            for x in &mut particles.position {
                *x += nozzle.velocity() * dt;
            }
            added += nozzle.feed(&mut particles, 0.0, 1000.0, &mut id).unwrap();
        }
        assert_eq!(added, 30);
        // Layers stay exactly dx apart along the jet.
        let mut s: Vec<f64> = particles
            .position
            .iter()
            .map(|&x| nozzle.axial(x))
            .collect();
        s.sort_by(f64::total_cmp);
        s.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
        for w in s.windows(2) {
            assert!((w[1] - w[0] - 0.001).abs() < 1e-9, "{w:?}");
        }
    }

    #[test]
    fn a_feed_that_would_pass_the_last_id_fails_with_every_given_id_unique() {
        let mut nozzle = Nozzle::<2>::new(0, &inlet(2), 0.001, 0.0026);
        let per_layer = nozzle.particles_per_layer() as u32;
        let mut particles = Particles::default();
        // Room for two layers of the buffer's three.
        let mut id = u32::MAX - 2 * per_layer - 1;
        assert_eq!(
            nozzle.feed(&mut particles, 0.0, 1000.0, &mut id),
            Err(crate::particles::IdsExhausted)
        );
        assert_eq!(particles.len(), 2 * per_layer as usize);
        let mut ids = particles.id.clone();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), particles.len(), "no id given twice");
        // Exactly room for the buffer: every id up to the last, u32::MAX itself left unused.
        let mut nozzle = Nozzle::<2>::new(0, &inlet(2), 0.001, 0.0026);
        let mut particles = Particles::default();
        let mut id = u32::MAX - 3 * per_layer;
        assert_eq!(
            nozzle.feed(&mut particles, 0.0, 1000.0, &mut id),
            Ok(3 * per_layer as u64)
        );
        assert_eq!(id, u32::MAX);
        assert_eq!(particles.id.last(), Some(&(u32::MAX - 1)));
    }

    #[test]
    fn waits_for_its_start_time() {
        let mut i = inlet(2);
        i.start_time = 0.1;
        let mut nozzle = Nozzle::<2>::new(0, &i, 0.001, 0.0026);
        let mut particles = Particles::default();
        let mut id = 0;
        assert_eq!(nozzle.feed(&mut particles, 0.05, 1000.0, &mut id), Ok(0));
        assert_eq!(nozzle.feed(&mut particles, 0.1, 1000.0, &mut id), Ok(30));
    }
}
