// Module `prelude`: the precision, `real` and its functions (sin_cos), first in every kernel.
#ifdef F64
#import prelude_f64
#else
#import prelude_f32
#endif
