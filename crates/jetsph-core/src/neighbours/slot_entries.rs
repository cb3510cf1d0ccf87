//! A slab's neighbour lists, stored compactly: each listed slot as its 16-bit distance ahead of
//! the slot that lists it, or, for a slab where some distance does not fit, as 32-bit slots.
//!
//! A slot lists the slots in the forward half of its stencil, which lie at most two layers of
//! cells further on in cell order (see `NeighbourLists`): a few hundred to some tens of
//! thousands of slots ahead, within 16 bits on the benchmarks, so the lists take half the
//! memory. A periodic wrap (a slot listing one behind it) or a layer of more than about twenty
//! thousand particles gives a distance that does not fit; that slab alone then keeps 32-bit
//! slots, so no pair is ever lost to the narrower form.

use std::ops::Range;

use super::LANES;

/// How a list entry names the slot it lists.
pub trait Entry: Copy + Send + Sync + 'static {
    /// Whether each of `slots` can be an entry in the list of slot `owner`: the search checks
    /// each range of candidates once, not each candidate.
    fn holds(owner: usize, slots: &Range<usize>) -> bool;
    /// The entry naming `slot` in the list of slot `owner` (which `holds` admits).
    fn of(slot: usize, owner: usize) -> Self;
    /// The slot this entry names in the list of slot `owner`: `base(owner) + offset()`.
    #[inline(always)]
    fn slot(self, owner: usize) -> usize {
        Self::base(owner) + self.offset()
    }
    /// The slot the entries of slot `owner`'s list count from (see `List::offset_chunks`).
    fn base(owner: usize) -> usize;
    /// How far this entry's slot lies past its list's `base`.
    fn offset(self) -> usize;
}

impl Entry for u16 {
    #[inline(always)]
    fn holds(owner: usize, slots: &Range<usize>) -> bool {
        slots.is_empty() || (slots.start >= owner && slots.end - 1 - owner <= u16::MAX as usize)
    }

    /// A 16-bit entry is the distance ahead of the owner.
    #[inline(always)]
    fn of(slot: usize, owner: usize) -> Self {
        (slot - owner) as u16
    }

    #[inline(always)]
    fn base(owner: usize) -> usize {
        owner
    }

    #[inline(always)]
    fn offset(self) -> usize {
        self as usize
    }
}

impl Entry for u32 {
    #[inline(always)]
    fn holds(_owner: usize, slots: &Range<usize>) -> bool {
        slots.end <= u32::MAX as usize + 1
    }

    /// A 32-bit entry is the slot itself.
    #[inline(always)]
    fn of(slot: usize, _owner: usize) -> Self {
        slot as u32
    }

    #[inline(always)]
    fn base(_owner: usize) -> usize {
        0
    }

    #[inline(always)]
    fn offset(self) -> usize {
        self as usize
    }
}

/// One slab's lists, in the narrow or the wide form.
pub enum SlabEntries {
    Near(Vec<u16>),
    Far(Vec<u32>),
}

impl Default for SlabEntries {
    fn default() -> Self {
        Self::Near(Vec::new())
    }
}

/// A list length, in chunks of `LANES` entries, that stands for "look it up in the slab's
/// long lengths": a slot's length takes one byte, where its list's start took four.
pub const LONG: u8 = u8::MAX;

/// The length to store for a list of `chunks` chunks, and whether it is long (`LONG`: its
/// length then goes to the slab's long lengths, in slot order).
#[inline(always)]
pub fn stored_length(chunks: usize) -> (u8, bool) {
    if chunks < LONG as usize {
        (chunks as u8, false)
    } else {
        (LONG, true)
    }
}

/// A slab's lists in one form, borrowed: slot `first + i`'s list is the `length(i)` chunks of
/// `LANES` entries after the lists of the slots before it, where `length(i)` is `lengths[i]`
/// or, when that is `LONG`, the next of `long` (a list of 255 chunks or more, 1,020 entries,
/// where a dam break's lists hold tens: never on the benchmarks, and still listed whole).
#[derive(Clone, Copy)]
pub struct Slab<'a, E: Entry> {
    pub(super) first: usize,
    pub(super) lengths: &'a [u8],
    pub(super) long: &'a [u32],
    pub(super) entries: &'a [E],
}

impl<'a, E: Entry> Slab<'a, E> {
    /// Every slot's list, in slot order (each knows its slot: `List::owner`): one walk over the
    /// lengths, each list beginning where the one before it ends.
    #[inline(always)]
    pub fn lists(self) -> impl Iterator<Item = List<'a, E>> + 'a {
        let entries = self.entries;
        let mut long = self.long.iter();
        let mut begin = 0;
        self.lengths.iter().enumerate().map(move |(i, &length)| {
            let chunks = if length == LONG {
                *long.next().expect("a long length for each LONG") as usize
            } else {
                length as usize
            };
            let end = begin + LANES * chunks;
            let list = List {
                owner: self.first + i,
                entries: &entries[begin..end],
            };
            begin = end;
            list
        })
    }
}

/// One slot's list, padded with the slot itself to whole lanes.
#[derive(Clone, Copy)]
pub struct List<'a, E: Entry> {
    owner: usize,
    entries: &'a [E],
}

impl<'a, E: Entry> List<'a, E> {
    /// The slot whose list this is.
    #[inline(always)]
    pub fn owner(&self) -> usize {
        self.owner
    }

    /// The listed slots, `LANES` at a time.
    #[inline(always)]
    pub fn chunks(self) -> impl Iterator<Item = [usize; LANES]> + 'a {
        let owner = self.owner;
        self.entries
            .chunks_exact(LANES)
            .map(move |c| [0, 1, 2, 3].map(|l| c[l].slot(owner)))
    }

    /// The slot the listed slots are counted from: the owner for 16-bit entries, 0 for
    /// 32-bit ones.
    #[inline(always)]
    pub fn base(&self) -> usize {
        E::base(self.owner)
    }

    /// The listed slots as offsets past `base()`, `LANES` at a time: a pair loop that
    /// addresses its arrays from the base once per list saves adding it to every entry.
    #[inline(always)]
    pub fn offset_chunks(self) -> impl Iterator<Item = [usize; LANES]> + 'a {
        self.entries
            .chunks_exact(LANES)
            .map(|c| [0, 1, 2, 3].map(|l| c[l].offset()))
    }

    /// The list one chunk at a time: its first chunk's entries and the rest of the list (which
    /// keeps its owner), or `None` once no chunk is left. A pair loop reads a chunk's offsets
    /// from its entries (`Entry::offset`) where it needs them, rather than carry all four.
    #[inline(always)]
    pub fn split_first_chunk(self) -> Option<(&'a [E; LANES], Self)> {
        let (first, rest) = self.entries.split_first_chunk::<LANES>()?;
        let rest = Self {
            owner: self.owner,
            entries: rest,
        };
        Some((first, rest))
    }

    /// The listed slots, one at a time.
    pub fn slots(self) -> impl Iterator<Item = usize> + 'a {
        let owner = self.owner;
        self.entries.iter().map(move |e| e.slot(owner))
    }

    /// The entries themselves, padding included (for the build's check).
    #[inline(always)]
    pub(super) fn entries(&self) -> &'a [E] {
        self.entries
    }

    /// How many entries the list holds, padding included.
    pub fn entry_count(&self) -> usize {
        self.entries.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `slots` written as entries of `owner`'s list and read back, where `holds` admits them.
    fn round_trip<E: Entry>(owner: usize, slots: Range<usize>) -> Option<Vec<usize>> {
        E::holds(owner, &slots).then(|| slots.map(|m| E::of(m, owner).slot(owner)).collect())
    }

    #[test]
    fn near_entries_round_trip_every_slot_they_admit() {
        let owner = 1000;
        let farthest = owner + u16::MAX as usize;
        // The owner itself (the padding), the slots just ahead, and up to the farthest a
        // 16-bit distance reaches.
        for slots in [
            owner..owner + 1,
            owner + 1..owner + 40,
            farthest - 3..farthest + 1,
        ] {
            let expected: Vec<usize> = slots.clone().collect();
            assert_eq!(
                round_trip::<u16>(owner, slots.clone()),
                Some(expected),
                "{slots:?}"
            );
        }
        assert!(u16::holds(owner, &(5..5)), "an empty range holds");
    }

    #[test]
    fn slots_too_far_ahead_or_behind_need_the_wide_form() {
        let owner = 1000;
        let beyond = owner + u16::MAX as usize + 1;
        for slots in [beyond - 2..beyond + 1, owner - 1..owner + 3] {
            assert_eq!(round_trip::<u16>(owner, slots.clone()), None, "{slots:?}");
            let expected: Vec<usize> = slots.clone().collect();
            assert_eq!(
                round_trip::<u32>(owner, slots.clone()),
                Some(expected),
                "{slots:?}"
            );
        }
    }

    #[test]
    fn a_slab_gives_each_slot_its_list_lane_by_lane() {
        // Slot 5 lists 6 and 9 (padded with itself), slot 6 lists 7, 8 and 9, slot 7 nothing,
        // slot 8 a long list (LONG chunks and one more: its length is in the long lengths),
        // slot 9 one chunk after it.
        let long: Vec<usize> = (0..LANES * (LONG as usize + 1))
            .map(|m| 9 + m % 7)
            .collect();
        let lists = [
            vec![5, 6, 9, 5],
            vec![7, 8, 9, 6],
            vec![],
            long,
            vec![10, 11, 9, 9],
        ];
        let first = 5;
        let mut lengths = Vec::new();
        let mut long_lengths = Vec::new();
        let mut entries = Vec::new();
        for (i, list) in lists.iter().enumerate() {
            let (length, is_long) = stored_length(list.len() / LANES);
            lengths.push(length);
            if is_long {
                long_lengths.push((list.len() / LANES) as u32);
            }
            entries.extend(list.iter().map(|&m| u16::of(m, first + i)));
        }
        assert_eq!(lengths, [1, 1, 0, LONG, 1]);
        let slab = Slab {
            first,
            lengths: &lengths,
            long: &long_lengths,
            entries: &entries,
        };
        let walked: Vec<Vec<usize>> = slab.lists().map(|l| l.slots().collect()).collect();
        assert_eq!(walked, lists, "the walk gives each slot's list");
        for (i, (list, expected)) in slab.lists().zip(&lists).enumerate() {
            let k = first + i;
            assert_eq!(list.owner(), k);
            assert_eq!(list.entry_count(), expected.len(), "slot {k}");
            let chunks: Vec<[usize; LANES]> = list.chunks().collect();
            assert_eq!(chunks.concat(), *expected, "slot {k}");
            let base = list.base();
            let offsets: Vec<usize> = list.offset_chunks().flatten().collect();
            assert_eq!(
                offsets.iter().map(|o| base + o).collect::<Vec<_>>(),
                *expected
            );
            // One chunk at a time, the same offsets, the owner kept.
            let (mut rest, mut split) = (list, Vec::new());
            while let Some((chunk, after)) = rest.split_first_chunk() {
                assert_eq!(after.owner(), k);
                split.extend(chunk.map(|e| e.offset()));
                rest = after;
            }
            assert_eq!(split, offsets, "slot {k}");
        }
    }
}
