//! Which walls a particle is near, four faces at a time, and the confinement that screen
//! serves (see `lennard_jones`).

use wide::f64x4;

use crate::lennard_jones::WallFace;
use crate::vector::Vector;

/// Which walls a particle is near: the faces' distances four at a time, so that the particles
/// far from every wall (nearly all of them) are told apart in a few instructions.
pub(crate) struct FaceScreen<const D: usize> {
    /// Groups of four faces, one slice: the screen runs for every particle of every
    /// evaluation, and three slices zipped cost more than its arithmetic.
    groups: Vec<FaceGroup<D>>,
}

/// Four faces, lane by lane.
struct FaceGroup<const D: usize> {
    /// The normals' components and the normals' dot their points (a padding face has normal 0
    /// and offset -inf: it is infinitely far from everything).
    normals: [f64x4; D],
    offsets: f64x4,
    /// The distance within which each face acts, m.
    reach: f64x4,
}

impl<const D: usize> FaceScreen<D> {
    /// A screen for `faces`, each acting within `reach(face)`.
    pub(crate) fn new(faces: &[WallFace<D>], reach: impl Fn(&WallFace<D>) -> f64) -> Self {
        let mut screen = Self { groups: Vec::new() };
        for group in faces.chunks(4) {
            let mut normals = [[0.0; 4]; D];
            let mut offsets = [f64::NEG_INFINITY; 4];
            let mut reaches = [0.0; 4];
            for (lane, face) in group.iter().enumerate() {
                for (row, component) in normals.iter_mut().zip(face.normal.0) {
                    row[lane] = component;
                }
                offsets[lane] = face.point.dot(face.normal);
                reaches[lane] = reach(face);
            }
            screen.groups.push(FaceGroup {
                normals: normals.map(f64x4::new),
                offsets: f64x4::new(offsets),
                // A margin far above the rounding of a distance, so that a particle the screen
                // passes over is beyond the reach by the faces' own arithmetic too.
                reach: f64x4::new(reaches.map(|r| r * (1.0 + 1e-6) + 1e-9)),
            });
        }
        screen
    }

    /// Whether `x` is within some face's reach (or its distance is not a number).
    #[inline(always)]
    pub(crate) fn near(&self, x: Vector<D>) -> bool {
        self.view().near(x)
    }

    /// The screen as a slice, for a loop over many particles to hold in registers: read
    /// through the screen, the groups' pointer and length are loaded again for each particle
    /// of a loop that stores through a raw pointer (which, for all the compiler knows, may
    /// write them).
    #[inline(always)]
    pub(crate) fn view(&self) -> ScreenView<'_, D> {
        ScreenView(&self.groups)
    }
}

/// A `FaceScreen`'s groups (see `FaceScreen::view`).
#[derive(Clone, Copy)]
pub(crate) struct ScreenView<'a, const D: usize>(&'a [FaceGroup<D>]);

impl<const D: usize> ScreenView<'_, D> {
    /// `FaceScreen::near`.
    #[inline(always)]
    pub(crate) fn near(self, x: Vector<D>) -> bool {
        self.0.iter().any(|group| {
            let mut distance = -group.offsets;
            for k in 0..D {
                distance = group.normals[k].mul_add(f64x4::splat(x[k]), distance);
            }
            // Not (distance >= reach), so that a NaN counts as near, as it did face by face.
            !distance.simd_ge(group.reach).all()
        })
    }
}

/// Puts a fluid particle that went behind a wall back onto it (`lennard_jones::confine`), after
/// a screen that passes over the particles in front of every face at once.
pub struct Confinement<const D: usize> {
    faces: Vec<WallFace<D>>,
    screen: FaceScreen<D>,
}

impl<const D: usize> Confinement<D> {
    pub fn new(faces: &[WallFace<D>]) -> Self {
        Self {
            faces: faces.to_vec(),
            screen: FaceScreen::new(faces, |_| 0.0),
        }
    }

    #[inline(always)]
    pub fn apply(&self, position: &mut Vector<D>, velocity: &mut Vector<D>) {
        if self.screen.near(*position) {
            crate::lennard_jones::confine(&self.faces, position, velocity);
        }
    }
}
