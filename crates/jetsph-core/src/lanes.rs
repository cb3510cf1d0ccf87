//! Four particles at a time: the per-particle records the pair loop reads, laid out so that
//! four neighbours load as whole AVX registers and turn into one register per quantity (four
//! lanes, one neighbour each) with a transpose, and the pair sums go back the same way.
//!
//! A record is `blocks::<D>()` blocks of four doubles, 32-byte aligned (2D: 64 bytes, the size
//! of a cache line, but not aligned to one, so a record may span two; 3D: 96 bytes):
//! - 2D: [x0, x1, v0, v1], [rho, P/rho^2, c, 1/rho];
//! - 3D: [x0, x1, x2, rho], [v0, v1, v2, P/rho^2], [c, 1/rho, 0, 0].
//!
//! A particle's sums are one block: [dv0/dt, dv1/dt, (dv2/dt,) drho/dt, (0)].

use wide::f64x4;

use crate::vector::Vector;

/// Blocks of four doubles in a record.
pub const fn blocks<const D: usize>() -> usize {
    if D == 2 {
        2
    } else {
        3
    }
}

/// What the pair loop reads of a particle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Record<const D: usize> {
    pub position: Vector<D>,
    pub velocity: Vector<D>,
    pub density: f64,
    /// P / rho^2, m^5/(kg s^2).
    pub pressure_term: f64,
    /// Local sound speed, m/s.
    pub sound_speed: f64,
    /// 1 / rho, m^3/kg.
    pub inverse_density: f64,
}

/// Writes `record` into its blocks.
#[inline(always)]
pub fn pack<const D: usize>(record: &Record<D>, out: &mut [f64x4]) {
    let mut values = [[0.0; 4]; 3];
    let r = record;
    if D == 2 {
        values[0] = [r.position[0], r.position[1], r.velocity[0], r.velocity[1]];
        values[1] = [r.density, r.pressure_term, r.sound_speed, r.inverse_density];
    } else {
        values[0][..D].copy_from_slice(&r.position.0);
        values[1][..D].copy_from_slice(&r.velocity.0);
        values[0][3] = r.density;
        values[1][3] = r.pressure_term;
        values[2] = [r.sound_speed, r.inverse_density, 0.0, 0.0];
    }
    for (block, values) in out.iter_mut().zip(values) {
        *block = f64x4::new(values);
    }
}

/// Reads a record from its blocks.
#[inline(always)]
pub fn unpack<const D: usize>(blocks: &[f64x4]) -> Record<D> {
    let a = blocks[0].to_array();
    let c = blocks[1].to_array();
    let mut position = Vector::<D>::zero();
    let mut velocity = Vector::<D>::zero();
    if D == 2 {
        for k in 0..D {
            position[k] = a[k];
            velocity[k] = a[D + k];
        }
        Record {
            position,
            velocity,
            density: c[0],
            pressure_term: c[1],
            sound_speed: c[2],
            inverse_density: c[3],
        }
    } else {
        let e = blocks[2].to_array();
        for k in 0..D {
            position[k] = a[k];
            velocity[k] = c[k];
        }
        Record {
            position,
            velocity,
            density: a[3],
            pressure_term: c[3],
            sound_speed: e[0],
            inverse_density: e[1],
        }
    }
}

/// The position in a record's blocks.
#[inline(always)]
pub fn position<const D: usize>(blocks: &[f64x4]) -> Vector<D> {
    let a = blocks[0].to_array();
    let mut x = Vector::<D>::zero();
    for k in 0..D {
        x[k] = a[k];
    }
    x
}

/// The velocity in a record's blocks.
#[inline(always)]
pub fn velocity<const D: usize>(blocks: &[f64x4]) -> Vector<D> {
    let mut v = Vector::<D>::zero();
    if D == 2 {
        let a = blocks[0].to_array();
        for k in 0..D {
            v[k] = a[D + k];
        }
    } else {
        let b = blocks[1].to_array();
        for k in 0..D {
            v[k] = b[k];
        }
    }
    v
}

/// The sound speed in a record's blocks.
#[inline(always)]
pub fn sound_speed<const D: usize>(blocks: &[f64x4]) -> f64 {
    if D == 2 {
        blocks[1].to_array()[2]
    } else {
        blocks[2].to_array()[0]
    }
}

/// Four records side by side: each field holds one neighbour per lane.
#[derive(Clone, Copy)]
pub struct Lanes<const D: usize> {
    pub position: [f64x4; D],
    pub velocity: [f64x4; D],
    pub density: f64x4,
    pub pressure_term: f64x4,
    pub sound_speed: f64x4,
    pub inverse_density: f64x4,
}

/// The records of slots `j` (four of them) from `records`, lane by lane.
///
/// # Safety
/// Every slot in `j` must hold a record: `blocks::<D>() * (j + 1) <= records.len()`.
#[inline(always)]
pub unsafe fn gather<const D: usize>(records: &[f64x4], j: [usize; 4]) -> Lanes<D> {
    let b = blocks::<D>();
    debug_assert!(j.iter().all(|&j| b * (j + 1) <= records.len()));
    let records = records.as_ptr();
    // SAFETY: the caller's promise.
    let block = |k: usize| unsafe {
        [
            *records.add(b * j[0] + k),
            *records.add(b * j[1] + k),
            *records.add(b * j[2] + k),
            *records.add(b * j[3] + k),
        ]
    };
    lanes_of(block)
}

/// The byte offset of the sum block `offset` slots on (one block a slot). The records of the
/// same slots lie `blocks::<D>()` times as far on, so a pair loop addresses a neighbour's
/// record and its sums from this one value, the record's with a scaled index: one shift a
/// neighbour, where the two strides took a copy and two shifts (`gather_at`).
#[inline(always)]
pub fn block_bytes(offset: usize) -> usize {
    #[allow(unused_mut)]
    let mut bytes = offset * std::mem::size_of::<f64x4>();
    // An empty barrier, which keeps the optimiser from folding the records' multiple back
    // into a shift of its own for each neighbour (without it the 2D dam break ran 5% more
    // instructions in all).
    #[cfg(target_arch = "x86_64")]
    // SAFETY: no instruction; the value passes through its register unchanged.
    unsafe {
        std::arch::asm!("/* {0} */", inout(reg) bytes, options(pure, nomem, nostack, preserves_flags));
    }
    bytes
}

/// `value`, through an empty barrier: the optimiser cannot move the operation that makes it
/// past this point (as for `block_bytes`).
#[inline(always)]
pub fn opaque(value: f64x4) -> f64x4 {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx"))]
    {
        use std::arch::x86_64::__m256d;
        // SAFETY: f64x4 is four doubles in an AVX register, as is __m256d; no instruction, the
        // value passes through its register unchanged.
        unsafe {
            let mut v: __m256d = std::mem::transmute(value);
            std::arch::asm!("/* {0} */", inout(ymm_reg) v, options(pure, nomem, nostack, preserves_flags));
            std::mem::transmute(v)
        }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "avx")))]
    {
        value
    }
}

/// `gather` for the slots whose sum blocks lie `bytes` (`block_bytes`) past those of the
/// slot whose record is at `records`.
///
/// # Safety
/// As `gather`, for each of those slots (the records at `records` shared through a pointer:
/// no thread writes them meanwhile).
#[inline(always)]
pub unsafe fn gather_at<const D: usize>(records: *const f64x4, bytes: [usize; 4]) -> Lanes<D> {
    let b = blocks::<D>();
    // SAFETY: the caller's promise.
    unsafe {
        let at = bytes.map(|t| records.byte_add(b * t));
        lanes_of(|k| [*at[0].add(k), *at[1].add(k), *at[2].add(k), *at[3].add(k)])
    }
}

/// A particle's record blocks made ready for `relative_at`: the lanes that the pair loop sums
/// (density, P/rho^2, sound speed, 1/rho) negated, exactly, so that one subtraction per block
/// gives each neighbour's differences (x_j - x_i, v_j - v_i) and sums (rho_j - (-rho_i), which
/// is rho_i + rho_j bit for bit) at once.
#[inline(always)]
pub fn relative_blocks<const D: usize>(blocks: &[f64x4]) -> [f64x4; 3] {
    let sign = -0.0;
    let masks: [[f64; 4]; 3] = if D == 2 {
        [[0.0; 4], [sign; 4], [0.0; 4]]
    } else {
        [
            [0.0, 0.0, 0.0, sign],
            [0.0, 0.0, 0.0, sign],
            [sign, sign, 0.0, 0.0],
        ]
    };
    let mut out = [f64x4::ZERO; 3];
    for (k, block) in blocks.iter().take(self::blocks::<D>()).enumerate() {
        out[k] = *block ^ f64x4::new(masks[k]);
    }
    out
}

/// The records of the slots whose sum blocks lie `bytes` (`block_bytes`) past those of the
/// slot whose record is at `records`, relative to a particle's (`relative_blocks`): each
/// neighbour's blocks minus the particle's, then lane by lane, so that the position and velocity
/// hold x_j - x_i and v_j - v_i and the rest rho_i + rho_j, P_i + P_j, c_i + c_j and
/// 1/rho_i + 1/rho_j, each bit for bit as the pair loop made them from `gather_at` and the
/// particle's splats. A subtraction per block and neighbour where those took a broadcast and a
/// spill per quantity and list: the 2D dam break's lists are three or four chunks long.
///
/// # Safety
/// As `gather_at`.
#[inline(always)]
pub unsafe fn relative_at<const D: usize>(
    records: *const f64x4,
    bytes: [usize; 4],
    mine: &[f64x4; 3],
) -> Lanes<D> {
    let b = blocks::<D>();
    // SAFETY: the caller's promise.
    unsafe {
        let at = bytes.map(|t| records.byte_add(b * t));
        lanes_of(|k| {
            [
                *at[0].add(k) - mine[k],
                *at[1].add(k) - mine[k],
                *at[2].add(k) - mine[k],
                *at[3].add(k) - mine[k],
            ]
        })
    }
}

/// Four records side by side from their blocks: `block(k)` is block k of each of the four.
#[inline(always)]
fn lanes_of<const D: usize>(block: impl Fn(usize) -> [f64x4; 4]) -> Lanes<D> {
    let mut position = [f64x4::ZERO; D];
    let mut velocity = [f64x4::ZERO; D];
    if D == 2 {
        let first = transpose(block(0));
        let second = transpose(block(1));
        position.copy_from_slice(&first[..D]);
        velocity.copy_from_slice(&first[D..2 * D]);
        Lanes {
            position,
            velocity,
            density: second[0],
            pressure_term: second[1],
            sound_speed: second[2],
            inverse_density: second[3],
        }
    } else {
        let first = transpose(block(0));
        let second = transpose(block(1));
        let third = transpose(block(2));
        position.copy_from_slice(&first[..D]);
        velocity.copy_from_slice(&second[..D]);
        Lanes {
            position,
            velocity,
            density: first[3],
            pressure_term: second[3],
            sound_speed: third[0],
            inverse_density: third[1],
        }
    }
}

/// Per-lane sums, one block per lane: `dv[k]` and `drho` hold one neighbour per lane.
#[inline(always)]
pub fn sums_by_lane<const D: usize>(dv: [f64x4; D], drho: f64x4) -> [f64x4; 4] {
    let mut rows = [f64x4::ZERO; 4];
    rows[..D].copy_from_slice(&dv);
    rows[D] = drho;
    transpose(rows)
}

/// A sum block from dv/dt and drho/dt.
#[inline(always)]
pub fn sum_block<const D: usize>(dv: Vector<D>, drho: f64) -> f64x4 {
    let mut values = [0.0; 4];
    values[..D].copy_from_slice(&dv.0);
    values[D] = drho;
    f64x4::new(values)
}

/// dv/dt and drho/dt from a sum block.
#[inline(always)]
pub fn split_sums<const D: usize>(block: f64x4) -> (Vector<D>, f64) {
    let values = block.to_array();
    let mut dv = Vector::<D>::zero();
    dv.0.copy_from_slice(&values[..D]);
    (dv, values[D])
}

/// The transpose of four rows of four: lane c of output r is lane r of input c.
#[inline(always)]
pub fn transpose(rows: [f64x4; 4]) -> [f64x4; 4] {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx"))]
    {
        use std::arch::x86_64::{
            __m256d, _mm256_permute2f128_pd, _mm256_unpackhi_pd, _mm256_unpacklo_pd,
        };
        // SAFETY: f64x4 is four doubles in an AVX register, as is __m256d; the intrinsics need
        // AVX, which this build enables.
        unsafe {
            let r: [__m256d; 4] = std::mem::transmute(rows);
            let t0 = _mm256_unpacklo_pd(r[0], r[1]);
            let t1 = _mm256_unpackhi_pd(r[0], r[1]);
            let t2 = _mm256_unpacklo_pd(r[2], r[3]);
            let t3 = _mm256_unpackhi_pd(r[2], r[3]);
            std::mem::transmute::<[__m256d; 4], [f64x4; 4]>([
                _mm256_permute2f128_pd(t0, t2, 0x20),
                _mm256_permute2f128_pd(t1, t3, 0x20),
                _mm256_permute2f128_pd(t0, t2, 0x31),
                _mm256_permute2f128_pd(t1, t3, 0x31),
            ])
        }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "avx")))]
    {
        let r = rows.map(|row| row.to_array());
        let column = |c: usize| f64x4::new([r[0][c], r[1][c], r[2][c], r[3][c]]);
        [column(0), column(1), column(2), column(3)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transpose_swaps_rows_and_lanes() {
        let rows: [f64x4; 4] =
            std::array::from_fn(|r| f64x4::new(std::array::from_fn(|c| (10 * r + c) as f64)));
        let columns = transpose(rows);
        for (c, column) in columns.iter().enumerate() {
            assert_eq!(
                column.to_array(),
                std::array::from_fn(|r| (10 * r + c) as f64)
            );
        }
    }

    fn record<const D: usize>(seed: f64) -> Record<D> {
        Record {
            position: Vector(std::array::from_fn(|k| seed + k as f64)),
            velocity: Vector(std::array::from_fn(|k| -seed - k as f64)),
            density: 1000.0 + seed,
            pressure_term: 2.0 * seed,
            sound_speed: 20.0 + seed,
            inverse_density: 1.0 / (1000.0 + seed),
        }
    }

    fn round_trip<const D: usize>() {
        let b = blocks::<D>();
        let mut records = vec![f64x4::ZERO; 6 * b];
        for s in 0..6 {
            pack(&record::<D>(s as f64), &mut records[b * s..b * s + b]);
        }
        for s in 0..6 {
            assert_eq!(unpack::<D>(&records[b * s..]), record::<D>(s as f64));
            assert_eq!(
                position::<D>(&records[b * s..]),
                record::<D>(s as f64).position
            );
        }
        // SAFETY: six records, slots below six.
        let lanes = unsafe { gather::<D>(&records, [5, 1, 4, 1]) };
        for (lane, s) in [5, 1, 4, 1].into_iter().enumerate() {
            let want = record::<D>(s as f64);
            for k in 0..D {
                assert_eq!(lanes.position[k].to_array()[lane], want.position[k]);
                assert_eq!(lanes.velocity[k].to_array()[lane], want.velocity[k]);
            }
            assert_eq!(lanes.density.to_array()[lane], want.density);
            assert_eq!(lanes.pressure_term.to_array()[lane], want.pressure_term);
            assert_eq!(lanes.sound_speed.to_array()[lane], want.sound_speed);
            assert_eq!(lanes.inverse_density.to_array()[lane], want.inverse_density);
        }
        // The same records addressed from slot 1 by their sum blocks' byte offsets.
        // SAFETY: slots 1 + offset are below six.
        let at = unsafe { gather_at::<D>(records[b..].as_ptr(), [4, 0, 3, 0].map(block_bytes)) };
        for k in 0..D {
            assert_eq!(at.position[k].to_array(), lanes.position[k].to_array());
            assert_eq!(at.velocity[k].to_array(), lanes.velocity[k].to_array());
        }
        assert_eq!(at.density.to_array(), lanes.density.to_array());
        assert_eq!(at.pressure_term.to_array(), lanes.pressure_term.to_array());
        assert_eq!(at.sound_speed.to_array(), lanes.sound_speed.to_array());
        assert_eq!(
            at.inverse_density.to_array(),
            lanes.inverse_density.to_array()
        );
        // Relative to slot 2: differences and sums, bit for bit as from the lanes and splats.
        let mine = relative_blocks::<D>(&records[2 * b..]);
        let me = record::<D>(2.0);
        // SAFETY: as above.
        let relative = unsafe {
            relative_at::<D>(records[b..].as_ptr(), [4, 0, 3, 0].map(block_bytes), &mine)
        };
        let same = |got: f64x4, want: f64x4| {
            assert_eq!(
                got.to_array().map(f64::to_bits),
                want.to_array().map(f64::to_bits)
            );
        };
        let splat = f64x4::splat;
        for k in 0..D {
            same(
                relative.position[k],
                lanes.position[k] - splat(me.position[k]),
            );
            same(
                relative.velocity[k],
                lanes.velocity[k] - splat(me.velocity[k]),
            );
        }
        same(relative.density, splat(me.density) + lanes.density);
        same(
            relative.pressure_term,
            splat(me.pressure_term) + lanes.pressure_term,
        );
        same(
            relative.sound_speed,
            splat(me.sound_speed) + lanes.sound_speed,
        );
        same(
            relative.inverse_density,
            splat(me.inverse_density) + lanes.inverse_density,
        );
        let dv: [f64x4; D] =
            std::array::from_fn(|k| f64x4::new(std::array::from_fn(|l| (10 * k + l) as f64)));
        let drho = f64x4::new([0.5, 1.5, 2.5, 3.5]);
        for (lane, block) in sums_by_lane(dv, drho).into_iter().enumerate() {
            let (a, d) = split_sums::<D>(block);
            assert_eq!(a, Vector(std::array::from_fn(|k| (10 * k + lane) as f64)));
            assert_eq!(d, 0.5 + lane as f64);
            assert_eq!(sum_block(a, d).to_array(), block.to_array());
        }
    }

    #[test]
    fn records_and_sums_round_trip_through_lanes_in_2d_and_3d() {
        round_trip::<2>();
        round_trip::<3>();
    }
}
