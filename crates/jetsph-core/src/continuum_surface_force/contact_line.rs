//! The contact-line force of Huber et al. (2016) on the particles that touch a wetted face (see
//! the module's text, "The contact row"), after the colour and curvature passes of `passes`.

use rayon::prelude::*;
use wide::f64x4;

use super::passes::{Capillary, Geometry};
use super::SurfaceTension;
use crate::kernel::Kernel;
use crate::lanes;
use crate::vector::Vector;

impl Capillary {
    /// The contact-line force of Huber et al. (2016), sigma (cos theta0 - cos theta_d) t
    /// 2 |grad c| / dx, on each particle that touches a face and whose normal the face set (see
    /// the module's text), theta_d from the normals of its neighbours that no face set.
    pub(super) fn contact_line<const D: usize, K: Kernel>(
        &mut self,
        kernel: &K,
        tension: &SurfaceTension,
        geometry: &Geometry<'_, D>,
    ) {
        let records = geometry.records;
        let blocks = lanes::blocks::<D>();
        let support = kernel.support_radius();
        let (normals, unwetted) = (&self.normals, &self.unwetted);
        let (curvature, colour) = (&self.curvature, &self.colour);
        let position = |slot: usize| lanes::position::<D>(&records[blocks * slot..]);
        self.contact
            .par_iter_mut()
            .enumerate()
            .with_min_len(1024)
            .for_each(|(k, out)| {
                *out = f64x4::ZERO;
                let raw = unwetted[k].to_array();
                if raw[3] == 0.0 {
                    return;
                }
                let me = position(k);
                let n = lanes::split_sums::<D>(unwetted[k]).0;
                let mut force = Vector::<D>::zero();
                for (f, face) in geometry.faces.iter().enumerate() {
                    if !tension.in_contact(face.distance(me)) {
                        continue;
                    }
                    let Some(t) = (n - face.normal * n.dot(face.normal)).normalized() else {
                        continue;
                    };
                    // theta_d: each free neighbour's normal carried back to the wall along its
                    // own cap (the inverse of `bent`), weighted by W_ij and its reliability.
                    let (mut sum, mut weight) = (0.0, 0.0);
                    geometry.grid.for_each_slot(
                        me,
                        geometry.grid.max_radius(),
                        position,
                        |slot, _, r2| {
                            let theirs = normals[slot].to_array();
                            if r2 >= support * support
                                || theirs[3] == 0.0
                                || unwetted[slot].to_array()[3] != 0.0
                            {
                                return;
                            }
                            let normal = lanes::split_sums::<D>(normals[slot]).0;
                            let bend = curvature[slot].to_array()[0] / (D as f64 - 1.0);
                            let depth = tension
                                .profile
                                .depth(lanes::split_sums::<D>(colour[slot]).1);
                            let cosine = normal.dot(face.normal) * (1.0 - depth * bend).max(0.5)
                                - face.distance(position(slot)) * bend;
                            let w = kernel.value(r2.sqrt()) * theirs[3];
                            sum += w * cosine;
                            weight += w;
                        },
                    );
                    if weight > 0.0 {
                        let dynamic = (sum / weight).clamp(-1.0, 1.0);
                        let unbalanced = tension.contact_cosine[f] - dynamic;
                        force += t
                            * (2.0 * tension.coefficient * unbalanced * raw[3] / tension.spacing());
                    }
                }
                *out = lanes::sum_block(force, 0.0);
            });
    }
}
