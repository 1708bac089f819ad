//! The gain sets a batch is handed: a [`Gains`] per set that the joints share (the paper's
//! layout), or rows of per-joint gains (a URDF chain's `--per-joint`).

use crate::model::controller::Gains;

/// The gain sets of one group: each a [`Gains`] the joints share (the paper's layout), or rows
/// of per-joint gains.
#[derive(Clone, Copy, Debug)]
pub enum GainSets<'a> {
    /// One gain set per entry, its four slots (ks, beta1, alpha2, alpha1) shared by the
    /// joints.
    Shared(&'a [Gains]),
    /// Rows of `dim` = k · `joints` values, gain by gain and joint by joint (ks_1..ks_n,
    /// beta1_1..beta1_n, ...): slot s of joint j is `row[s · joints + j]`.
    PerJoint {
        /// The rows, one after another.
        rows: &'a [f64],
        /// Values per row.
        dim: usize,
        /// The chain's joints n.
        joints: usize,
    },
}

impl GainSets<'_> {
    /// How many gain sets.
    pub fn len(&self) -> usize {
        match self {
            GainSets::Shared(g) => g.len(),
            GainSets::PerJoint { rows, dim, .. } => rows.len() / dim,
        }
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Slot `slot` (0 ks, 1 beta1, 2 alpha2, 3 alpha1; another law's gains in the same order)
    /// of gain set `set` at joint `joint`; None for a slot the set does not have (α1 of a set
    /// of three). A joint past the chain's (a padding joint at rest) takes the last joint's.
    #[inline]
    pub fn slot(&self, set: usize, slot: usize, joint: usize) -> Option<f64> {
        match *self {
            GainSets::Shared(g) => {
                let g = &g[set];
                match slot {
                    0 => Some(g.ks),
                    1 => Some(g.beta1),
                    2 => Some(g.alpha2),
                    _ => g.alpha1,
                }
            }
            GainSets::PerJoint { rows, dim, joints } => (slot < dim / joints)
                .then(|| rows[set * dim + slot * joints + joint.min(joints - 1)]),
        }
    }

    /// Gain sets `start..end`.
    pub fn range(&self, start: usize, end: usize) -> GainSets<'_> {
        match *self {
            GainSets::Shared(g) => GainSets::Shared(&g[start..end]),
            GainSets::PerJoint { rows, dim, joints } => GainSets::PerJoint {
                rows: &rows[start * dim..end * dim],
                dim,
                joints,
            },
        }
    }

    /// Gain set `set` alone.
    pub fn one(&self, set: usize) -> GainSets<'_> {
        match *self {
            GainSets::Shared(g) => GainSets::Shared(std::slice::from_ref(&g[set])),
            GainSets::PerJoint { rows, dim, joints } => GainSets::PerJoint {
                rows: &rows[set * dim..(set + 1) * dim],
                dim,
                joints,
            },
        }
    }
}
