//! A number that counts the floating-point operations done on it (`sin_cos` as
//! [`SIN_COS_FLOPS`], `sgn` as none): counts the work of the model's kernel.

use super::*;
use std::cell::Cell;

thread_local! {
    static FLOPS: Cell<u64> = const { Cell::new(0) };
}

fn add(n: u64) {
    FLOPS.with(|c| c.set(c.get() + n));
}

/// Operations counted on this thread since the last call.
pub fn take() -> u64 {
    FLOPS.with(|c| c.replace(0))
}

/// An `f64` whose every arithmetic operation adds to this thread's count (see [`take`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Counted(pub f64);

macro_rules! counted_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for Counted {
            type Output = Counted;
            fn $f(self, o: Counted) -> Counted {
                add(1);
                Counted(self.0 $op o.0)
            }
        }
    };
}
counted_op!(Add, add, +);
counted_op!(Sub, sub, -);
counted_op!(Mul, mul, *);
counted_op!(Div, div, /);

impl Neg for Counted {
    type Output = Counted;
    fn neg(self) -> Counted {
        Counted(-self.0)
    }
}

impl Real for Counted {
    fn splat(x: f64) -> Self {
        Counted(x)
    }
    fn sin_cos(self) -> (Self, Self) {
        add(SIN_COS_FLOPS);
        let (s, c) = sin_cos(self.0);
        (Counted(s), Counted(c))
    }
    fn sqrt(self) -> Self {
        add(1);
        Counted(self.0.sqrt())
    }
    fn sgn(self) -> Self {
        Counted(self.0.sgn())
    }
    fn clamp_abs(self, limit: Self) -> Self {
        Counted(clamp_abs(self.0, limit.0))
    }
    fn abs(self) -> Self {
        Counted(self.0.abs())
    }
    fn max_of(self, o: Self) -> Self {
        Counted(max_of(self.0, o.0))
    }
    fn unless_winding(self, tau: Self, limit: Self) -> Self {
        Counted(unless_winding(self.0, tau.0, limit.0))
    }
    fn inside(self, limit: Self) -> Self {
        Counted(inside(self.0, limit.0))
    }
}
