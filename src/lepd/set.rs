//! Bitsets over landmark indices and partial presence assignments.

use super::LandmarkIndex;

/// A set of landmark indices, as a growable bitset of u64 words (no size limit).
///
/// Equality and hashing ignore trailing zero words, so sets built in different orders compare
/// equal and can key hash maps.
#[derive(Default, Debug)]
pub struct LandmarkSet {
    words: Vec<u64>,
}

// By hand for `clone_from`, which reuses the allocation (BRULE's inner loops rebuild scratch
// sets and assignments per mixture component; the derived `clone_from` allocates every time).
impl Clone for LandmarkSet {
    fn clone(&self) -> Self {
        Self {
            words: self.words.clone(),
        }
    }

    fn clone_from(&mut self, source: &Self) {
        self.words.clone_from(&source.words);
    }
}

impl LandmarkSet {
    /// The empty set.
    pub fn new() -> Self {
        Self { words: Vec::new() }
    }

    /// The set {0, 1, ..., n-1}.
    pub fn full(n: usize) -> Self {
        let mut s = Self::new();
        for i in 0..n {
            s.insert(i);
        }
        s
    }

    /// Adds `i`; returns whether it was newly inserted.
    pub fn insert(&mut self, i: LandmarkIndex) -> bool {
        let (w, b) = (i / 64, i % 64);
        if self.words.len() <= w {
            self.words.resize(w + 1, 0);
        }
        let was = self.words[w] & (1 << b) != 0;
        self.words[w] |= 1 << b;
        !was
    }

    /// Removes `i`; returns whether it was present.
    pub fn remove(&mut self, i: LandmarkIndex) -> bool {
        let (w, b) = (i / 64, i % 64);
        match self.words.get_mut(w) {
            Some(word) => {
                let was = *word & (1 << b) != 0;
                *word &= !(1 << b);
                self.trim();
                was
            }
            None => false,
        }
    }

    /// Whether `i` is in the set.
    pub fn contains(&self, i: LandmarkIndex) -> bool {
        self.words
            .get(i / 64)
            .is_some_and(|w| w & (1 << (i % 64)) != 0)
    }

    /// Number of elements.
    pub fn len(&self) -> usize {
        self.words.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.words.iter().all(|&w| w == 0)
    }

    /// Elements in increasing order.
    pub fn iter(&self) -> impl Iterator<Item = LandmarkIndex> + '_ {
        SetBits::new(self.words.len(), move |wi| self.word(wi))
    }

    /// Set union.
    pub fn union(&self, other: &Self) -> Self {
        let n = self.words.len().max(other.words.len());
        let words = (0..n)
            .map(|i| self.word(i) | other.word(i))
            .collect::<Vec<_>>();
        let mut s = Self { words };
        s.trim();
        s
    }

    /// Set intersection.
    pub fn intersection(&self, other: &Self) -> Self {
        let n = self.words.len().min(other.words.len());
        let mut s = Self {
            words: (0..n).map(|i| self.word(i) & other.word(i)).collect(),
        };
        s.trim();
        s
    }

    /// Elements of `self` not in `other`.
    pub fn difference(&self, other: &Self) -> Self {
        let mut s = Self {
            words: (0..self.words.len())
                .map(|i| self.word(i) & !other.word(i))
                .collect(),
        };
        s.trim();
        s
    }

    /// Whether every element of `self` is in `other`.
    pub fn is_subset(&self, other: &Self) -> bool {
        (0..self.words.len()).all(|i| self.word(i) & !other.word(i) == 0)
    }

    /// Whether the two sets share no element.
    pub fn is_disjoint(&self, other: &Self) -> bool {
        (0..self.words.len().min(other.words.len())).all(|i| self.word(i) & other.word(i) == 0)
    }

    /// |self ∩ other|, without allocating (an LEPD's inner loop).
    pub fn intersection_len(&self, other: &Self) -> usize {
        self.words
            .iter()
            .zip(&other.words)
            .map(|(a, b)| (a & b).count_ones() as usize)
            .sum()
    }

    /// Elements of `self ∩ other` in increasing order, without allocating.
    pub fn iter_intersection<'a>(
        &'a self,
        other: &'a Self,
    ) -> impl Iterator<Item = LandmarkIndex> + 'a {
        let n = self.words.len().min(other.words.len());
        SetBits::new(n, move |wi| self.word(wi) & other.word(wi))
    }

    /// The largest element, if any.
    pub fn max(&self) -> Option<LandmarkIndex> {
        let wi = self.words.iter().rposition(|&w| w != 0)?;
        let w = self.words.get(wi).copied().unwrap_or(0);
        Some(wi * 64 + 63 - w.leading_zeros() as usize)
    }

    fn word(&self, i: usize) -> u64 {
        self.words.get(i).copied().unwrap_or(0)
    }

    fn trim(&mut self) {
        while self.words.last() == Some(&0) {
            self.words.pop();
        }
    }
}

/// The indices of the set bits of `word(0), word(1), ..., word(len - 1)` (word `wi` holds
/// indices `64 wi .. 64 wi + 63`), increasing. A plain loop rather than `flat_map`, which the
/// LEPDs' inner loops (one call per BRULE mixture child) pay for.
struct SetBits<F> {
    word: F,
    len: usize,
    next_word: usize,
    bits: u64,
}

impl<F: FnMut(usize) -> u64> SetBits<F> {
    fn new(len: usize, word: F) -> Self {
        Self {
            word,
            len,
            next_word: 0,
            bits: 0,
        }
    }
}

impl<F: FnMut(usize) -> u64> Iterator for SetBits<F> {
    type Item = LandmarkIndex;

    fn next(&mut self) -> Option<LandmarkIndex> {
        while self.bits == 0 {
            if self.next_word >= self.len {
                return None;
            }
            self.bits = (self.word)(self.next_word);
            self.next_word += 1;
        }
        let b = self.bits.trailing_zeros() as usize;
        self.bits &= self.bits - 1;
        Some((self.next_word - 1) * 64 + b)
    }
}

impl PartialEq for LandmarkSet {
    fn eq(&self, other: &Self) -> bool {
        let n = self.words.len().max(other.words.len());
        (0..n).all(|i| self.word(i) == other.word(i))
    }
}
impl Eq for LandmarkSet {}

impl std::hash::Hash for LandmarkSet {
    fn hash<H: std::hash::Hasher>(&self, state: &mut H) {
        let mut n = self.words.len();
        while n > 0 && self.words[n - 1] == 0 {
            n -= 1;
        }
        self.words[..n].hash(state);
    }
}

impl FromIterator<LandmarkIndex> for LandmarkSet {
    fn from_iter<T: IntoIterator<Item = LandmarkIndex>>(iter: T) -> Self {
        let mut s = Self::new();
        for i in iter {
            s.insert(i);
        }
        s
    }
}

/// A partial presence assignment: the landmarks in `decided` have a known presence, and
/// `present ⊆ decided` lists those that are present. Undecided landmarks are unknown.
///
/// This is the key of one BRULE mixture component (a "consistent set" of configurations).
#[derive(Default, Debug, PartialEq, Eq, Hash)]
pub struct Assignment {
    decided: LandmarkSet,
    present: LandmarkSet,
}

// By hand for an allocation-free `clone_from` (see `LandmarkSet`).
impl Clone for Assignment {
    fn clone(&self) -> Self {
        Self {
            decided: self.decided.clone(),
            present: self.present.clone(),
        }
    }

    fn clone_from(&mut self, source: &Self) {
        self.decided.clone_from(&source.decided);
        self.present.clone_from(&source.present);
    }
}

impl Assignment {
    /// The empty assignment (nothing decided).
    pub fn new() -> Self {
        Self::default()
    }

    /// An assignment deciding every landmark in `decided`; those in `present` are present.
    /// Elements of `present` outside `decided` are ignored.
    pub fn from_sets(decided: LandmarkSet, present: &LandmarkSet) -> Self {
        let present = present.intersection(&decided);
        Self { decided, present }
    }

    /// A full assignment over `members`: exactly the elements of `present` are present.
    pub fn full(members: &LandmarkSet, present: &LandmarkSet) -> Self {
        Self::from_sets(members.clone(), present)
    }

    /// Decides landmark `i`.
    pub fn set(&mut self, i: LandmarkIndex, is_present: bool) {
        self.decided.insert(i);
        if is_present {
            self.present.insert(i);
        } else {
            self.present.remove(i);
        }
    }

    /// Makes landmark `i` undecided again.
    pub fn unset(&mut self, i: LandmarkIndex) {
        self.decided.remove(i);
        self.present.remove(i);
    }

    /// `Some(presence)` if `i` is decided.
    pub fn get(&self, i: LandmarkIndex) -> Option<bool> {
        self.decided.contains(i).then(|| self.present.contains(i))
    }

    /// The decided landmarks.
    pub fn decided(&self) -> &LandmarkSet {
        &self.decided
    }

    /// The decided landmarks that are present.
    pub fn present(&self) -> &LandmarkSet {
        &self.present
    }

    /// The decided landmarks that are absent.
    pub fn absent(&self) -> LandmarkSet {
        self.decided.difference(&self.present)
    }

    /// Whether some decided-absent landmark lies outside `members` (such an assignment has
    /// probability 0 under an LEPD with these members). No allocation.
    pub fn has_absent_outside(&self, members: &LandmarkSet) -> bool {
        self.decided
            .words
            .iter()
            .enumerate()
            .any(|(i, &d)| d & !self.present.word(i) & !members.word(i) != 0)
    }

    /// (number present, number absent) among the decided landmarks in `members`. No
    /// allocation.
    pub fn counts_within(&self, members: &LandmarkSet) -> (usize, usize) {
        let present = self.present.intersection_len(members);
        let decided = self.decided.intersection_len(members);
        (present, decided - present)
    }

    /// Decided-absent landmarks within `members`, increasing, without allocating.
    pub fn iter_absent_within<'a>(
        &'a self,
        members: &'a LandmarkSet,
    ) -> impl Iterator<Item = LandmarkIndex> + 'a {
        let n = self.decided.words.len().min(members.words.len());
        SetBits::new(n, move |wi| {
            self.decided.word(wi) & members.word(wi) & !self.present.word(wi)
        })
    }

    /// Number of decided landmarks.
    pub fn len(&self) -> usize {
        self.decided.len()
    }

    /// Whether nothing is decided.
    pub fn is_empty(&self) -> bool {
        self.decided.is_empty()
    }

    /// Whether the two assignments agree on every landmark both decide.
    pub fn is_consistent_with(&self, other: &Self) -> bool {
        let both = self.decided.intersection(&other.decided);
        self.present.intersection(&both) == other.present.intersection(&both)
    }

    /// The union of two consistent assignments, or `None` if they conflict.
    pub fn merged(&self, other: &Self) -> Option<Self> {
        self.is_consistent_with(other).then(|| Self {
            decided: self.decided.union(&other.decided),
            present: self.present.union(&other.present),
        })
    }

    /// The assignment restricted to the landmarks in `subset`.
    pub fn restricted(&self, subset: &LandmarkSet) -> Self {
        let decided = self.decided.intersection(subset);
        Self::from_sets(decided, &self.present)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn sets_beyond_64_landmarks_work() {
        let s: LandmarkSet = [3, 64, 200].into_iter().collect();
        assert!(s.contains(200) && s.contains(64) && !s.contains(63));
        assert_eq!(s.iter().collect::<Vec<_>>(), vec![3, 64, 200]);
        assert_eq!(s.len(), 3);
    }

    #[test]
    fn equality_and_hash_ignore_trailing_zero_words() {
        let mut a: LandmarkSet = [1, 130].into_iter().collect();
        a.remove(130);
        let b: LandmarkSet = [1].into_iter().collect();
        assert_eq!(a, b);
        let h: HashSet<LandmarkSet> = [a, b].into_iter().collect();
        assert_eq!(h.len(), 1);
    }

    #[test]
    fn merging_detects_conflicts() {
        let mut a = Assignment::new();
        a.set(1, true);
        a.set(2, false);
        let mut b = Assignment::new();
        b.set(2, false);
        b.set(5, true);
        let m = a.merged(&b).expect("consistent");
        assert_eq!(m.get(1), Some(true));
        assert_eq!(m.get(5), Some(true));
        assert_eq!(m.get(2), Some(false));
        assert_eq!(m.get(3), None);
        let mut c = Assignment::new();
        c.set(1, false);
        assert!(a.merged(&c).is_none());
    }

    #[test]
    fn allocation_free_queries_match_the_set_operations() {
        let a: LandmarkSet = [1, 5, 64, 70, 190].into_iter().collect();
        let b: LandmarkSet = [5, 64, 71, 190, 300].into_iter().collect();
        let both = a.intersection(&b);
        assert_eq!(a.intersection_len(&b), both.len());
        assert_eq!(
            a.iter_intersection(&b).collect::<Vec<_>>(),
            both.iter().collect::<Vec<_>>()
        );
        assert_eq!(b.max(), Some(300));
        assert_eq!(LandmarkSet::new().max(), None);

        let mut q = Assignment::new();
        q.set(5, true);
        q.set(64, false);
        q.set(190, false);
        q.set(2, false);
        assert_eq!(q.counts_within(&a), (1, 2));
        assert!(q.has_absent_outside(&a)); // landmark 2
        q.unset(2);
        assert!(!q.has_absent_outside(&a));
        assert_eq!(q.iter_absent_within(&a).collect::<Vec<_>>(), vec![64, 190]);
        assert_eq!(q.get(2), None);
        assert_eq!(q.len(), 3);
    }
}
