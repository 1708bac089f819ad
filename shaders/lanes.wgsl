// Module `lanes`: one closed loop per invocation (GPUs), or four (LANES4: CPU adapters).
#ifdef LANES4
#import lanes2
#else
#import lanes1
#endif
