/* The forward and backward passes of trajectory._speed_profile_py, in C (trajectory._speed_profile).
 *
 * `prev**2` on a Python float calls libm's pow(prev, 2.0), which may differ from prev * prev in the
 * last bit: this code calls the same pow through a volatile pointer (so the compiler cannot fold it
 * into a product), and is compiled with -ffp-contract=off (no fused multiply-add for a * b + c).
 * The two give the same speeds bit for bit (tests/test_trajectory.py). */
#include <math.h>
static double (*volatile libm_pow)(double, double) = pow;
void speed_profile(const double *caps, const double *ds, long n, double v0, double two_acc,
                   double two_dec, double *fwd, double *out)
{
    double prev = v0, x;
    long i;
    fwd[0] = prev;
    for (i = 1; i < n; i++) {
        x = sqrt(libm_pow(prev, 2.0) + two_acc * ds[i - 1]);
        prev = x < caps[i] ? x : caps[i];
        fwd[i] = prev;
    }
    prev = 0.0;
    out[n - 1] = prev;
    for (i = n - 2; i >= 0; i--) {
        x = sqrt(libm_pow(prev, 2.0) + two_dec * ds[i]);
        prev = x < fwd[i] ? x : fwd[i];
        out[i] = prev;
    }
}
