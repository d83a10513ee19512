//! A sampled row's runs that hold candidates, as the band test finds
//! them and the detector keeps them between its two passes.

/// The runs of a sampled row that hold candidates: first and last index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Span {
    pub(super) first: u16,
    pub(super) last: u16,
}

impl Span {
    pub(super) const EMPTY: Self = Self {
        first: u16::MAX,
        last: 0,
    };
    pub(super) const ALL: Self = Self {
        first: 0,
        last: u16::MAX,
    };

    pub(super) fn is_empty(&self) -> bool {
        self.first > self.last
    }

    pub(super) fn with(self, run: u16) -> Self {
        Self {
            first: self.first.min(run),
            last: self.last.max(run),
        }
    }

    pub(super) fn union(self, o: Self) -> Self {
        Self {
            first: self.first.min(o.first),
            last: self.last.max(o.last),
        }
    }

    /// One run more on either side (a neighbour's candidate at a run's edge).
    pub(super) fn widened(self) -> Self {
        if self.is_empty() {
            return self;
        }
        Self {
            first: self.first.saturating_sub(1),
            last: self.last.saturating_add(1),
        }
    }
}
