//! One function compiled for several instruction sets and chosen at run time:
//! [`multiversion!`](crate::isa::multiversion).
//!
//! A function that runs a hot loop is compiled once per instruction set, each copy with that
//! set's target features, and a dispatcher calls the first copy whose features the CPU has
//! (`is_x86_feature_detected!`, cached after its first call), else the baseline copy, which
//! runs on any CPU the crate is built for. Off x86-64 only the baseline is compiled.

/// Emits `fn NAME` that runs the first variant whose features this CPU has, else the
/// baseline, each variant a function of its own compiled with `#[target_feature]`.
///
/// ```text
/// multiversion! {
///     /// Docs of the dispatcher.
///     #[inline(always)]
///     pub fn name[T: Real, const N: usize](a: &A<N>, x: &[T; N]) -> [T; N];
///     avx512: "avx512f,avx512dq,avx512vl,avx2,fma" if ["avx512f", "avx512dq", "fma"] => { body }
///     avx2: "avx2,fma" if ["avx2", "fma"] => { body }
///     #[inline(never)]
///     _ => { body }
/// }
/// ```
///
/// The generic parameters go in brackets. A generic the arguments do not fix is named in a
/// turbofish after them (`fn run[..., const S: bool]::<D, N, S>(...)`), so that the copies
/// can be called with it. Each variant is `TAG: "FEATURES" if ["DETECTED", ...]`: its
/// function's name (`NAME::TAG` in a profile), the features it is compiled with, and those
/// detected before it is called (the others follow from them); `if (GUARD) && [...]` adds a
/// condition on the arguments, tested first. The bodies read the arguments by their names;
/// attributes before `_` go on the baseline's function (`NAME::baseline`).
///
/// The short form `fma => { body }` is the usual pair for f64 code: `avx512` (with DQ and
/// VL) and `avx2`, each with FMA, then `_` with the attributes given after `fma` (`fma
/// #[inline(never)] => { body }`).
macro_rules! multiversion {
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident [$($gen:tt)*] $(::<$($p:tt),+>)?
        ($($arg:ident : $ty:ty),* $(,)?) $(-> $ret:ty)?;
        fma $(#[$bmeta:meta])* => $body:block
    ) => {
        $crate::isa::multiversion! {
            $(#[$meta])*
            $vis fn $name [$($gen)*] $(::<$($p),+>)? ($($arg: $ty),*) $(-> $ret)?;
            avx512: "avx512f,avx512dq,avx512vl,avx2,fma" if ["avx512f", "avx512dq", "fma"] => $body
            avx2: "avx2,fma" if ["avx2", "fma"] => $body
            $(#[$bmeta])*
            _ => $body
        }
    };
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident [$($gen:tt)*] $(::<$($p:tt),+>)?
        ($($arg:ident : $ty:ty),* $(,)?) $(-> $ret:ty)?;
        $($variants:tt)*
    ) => {
        $(#[$meta])*
        $vis fn $name<$($gen)*>($($arg: $ty),*) $(-> $ret)? {
            $crate::isa::multiversion!(
                @variants [[$($gen)*] [$(::<$($p),+>)?] [$($arg: $ty),*] [$($arg),*] [$(-> $ret)?]]
                $($variants)*
            )
        }
    };
    // One variant: its copy, called if the guard holds and the features are detected; then
    // the next.
    (
        @variants [[$($gen:tt)*] [$($p:tt)*] [$($params:tt)*] [$($args:tt)*] [$($ret:tt)*]]
        $tag:ident: $enable:literal if $(($guard:expr) &&)? [$($feat:tt),+] => $vbody:block
        $($rest:tt)*
    ) => {{
        #[cfg(target_arch = "x86_64")]
        {
            // A copy need not read what only the guard reads.
            #[allow(unused_variables)]
            #[target_feature(enable = $enable)]
            fn $tag<$($gen)*>($($params)*) $($ret)* $vbody
            if $($guard &&)? $(std::arch::is_x86_feature_detected!($feat))&&+ {
                // SAFETY: the features it is compiled with were detected.
                return unsafe { $tag $($p)* ($($args)*) };
            }
        }
        $crate::isa::multiversion!(
            @variants [[$($gen)*] [$($p)*] [$($params)*] [$($args)*] [$($ret)*]]
            $($rest)*
        )
    }};
    // The baseline, on any CPU.
    (
        @variants [[$($gen:tt)*] [$($p:tt)*] [$($params:tt)*] [$($args:tt)*] [$($ret:tt)*]]
        $(#[$bmeta:meta])*
        _ => $body:block
    ) => {{
        $(#[$bmeta])*
        fn baseline<$($gen)*>($($params)*) $($ret)* $body
        baseline $($p)* ($($args)*)
    }};
}

pub(crate) use multiversion;
