//! Lane vectors for the lanes engine: `V`, one f64 per realisation stepped in lockstep, with
//! element-wise arithmetic the compiler turns into SIMD (plain arrays, checked in the generated
//! code: AVX2 `vmulpd`/`vaddpd`/`vsqrtpd`/`vblendvpd` on ymm registers inside the engine's
//! `target_feature` entry, `perf annotate`), masks `M`
//! for what branches in the scalar reference, and branch-free sin/cos, atan2 and ln.
//!
//! The transcendentals are Cephes' double-precision approximations (S. L. Moshier, "Methods and
//! Programs for Mathematical Functions", 1989; the same coefficients as Cephes `sin.c`, `atan.c`,
//! `log.c`), evaluated with IEEE operations and fused multiply-adds where written
//! (`V::mul_add`: one rounding, as IEEE 754 defines it, so the same bits whether a CPU's FMA
//! unit or libm's `fma` computes it): within 2 ulp of the correctly rounded value over the
//! arguments the engine gives them (tests below against the platform's libm), and identical on
//! every CPU, whatever SIMD width runs them (no multiply-add is contracted by the compiler).

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// Realisations stepped together: 8 f64, one AVX-512 register or two AVX2 registers a vector
/// (16 lanes measured no faster on AVX-512, with more page faults; on AVX2 two independent chains
/// hide the latency of the DP step's long dependency chains; measured 3.4e6 against 2.5-3.2e6
/// realisation-steps/s for 4 lanes on one core, BENCHMARKS.md).
pub const LANES: usize = 8;

/// One f64 per lane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct V(pub [f64; LANES]);

/// One mask per lane: all bits set where true (as SIMD compares give them).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct M(pub [u64; LANES]);

/// Lane-wise `f` of one vector, as a loop the compiler vectorises.
#[inline(always)]
fn each(a: [f64; LANES], f: impl Fn(f64) -> f64) -> [f64; LANES] {
    let mut r = [0.0; LANES];
    for i in 0..LANES {
        r[i] = f(a[i]);
    }
    r
}

/// Lane-wise `f` of two vectors.
#[inline(always)]
fn each2(a: [f64; LANES], b: [f64; LANES], f: impl Fn(f64, f64) -> f64) -> [f64; LANES] {
    let mut r = [0.0; LANES];
    for i in 0..LANES {
        r[i] = f(a[i], b[i]);
    }
    r
}

/// Lane-wise comparison.
#[inline(always)]
fn test(a: [f64; LANES], b: [f64; LANES], f: impl Fn(f64, f64) -> bool) -> M {
    let mut r = [0u64; LANES];
    for i in 0..LANES {
        r[i] = if f(a[i], b[i]) { u64::MAX } else { 0 };
    }
    M(r)
}

impl V {
    #[inline(always)]
    pub fn splat(x: f64) -> Self {
        V([x; LANES])
    }
    #[inline(always)]
    pub fn zero() -> Self {
        V([0.0; LANES])
    }
    #[inline(always)]
    pub fn map(self, f: impl Fn(f64) -> f64) -> Self {
        V(each(self.0, f))
    }
    #[inline(always)]
    pub fn zip(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        V(each2(self.0, o.0, f))
    }
    /// self * a + b with one rounding (IEEE fused multiply-add: the same bits on every CPU).
    #[inline(always)]
    pub fn mul_add(self, a: Self, b: Self) -> Self {
        let mut r = [0.0; LANES];
        for i in 0..LANES {
            r[i] = self.0[i].mul_add(a.0[i], b.0[i]);
        }
        V(r)
    }
    /// c[0] a[0] + c[1] a[1] + c[2] a[2], by fused multiply-adds.
    #[inline(always)]
    pub fn dot3(c: [f64; 3], a: [V; 3]) -> Self {
        V::splat(c[2]).mul_add(a[2], V::splat(c[1]).mul_add(a[1], c[0] * a[0]))
    }
    #[inline(always)]
    pub fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    pub fn abs(self) -> Self {
        self.map(f64::abs)
    }
    #[inline(always)]
    pub fn max(self, o: Self) -> Self {
        self.zip(o, |a, b| if a > b { a } else { b })
    }
    #[inline(always)]
    pub fn min(self, o: Self) -> Self {
        self.zip(o, |a, b| if a < b { a } else { b })
    }
    #[inline(always)]
    pub fn clamp(self, lo: Self, hi: Self) -> Self {
        self.max(lo).min(hi)
    }
    #[inline(always)]
    pub fn floor(self) -> Self {
        self.map(f64::floor)
    }
    /// Round half to even (as `f64::round_ties_even`).
    #[inline(always)]
    pub fn round(self) -> Self {
        self.map(f64::round_ties_even)
    }
    #[inline(always)]
    pub fn copysign(self, sign: Self) -> Self {
        self.zip(sign, f64::copysign)
    }
    #[inline(always)]
    pub fn lt(self, o: Self) -> M {
        test(self.0, o.0, |a, b| a < b)
    }
    #[inline(always)]
    pub fn le(self, o: Self) -> M {
        test(self.0, o.0, |a, b| a <= b)
    }
    #[inline(always)]
    pub fn gt(self, o: Self) -> M {
        test(self.0, o.0, |a, b| a > b)
    }
    #[inline(always)]
    pub fn ne(self, o: Self) -> M {
        test(self.0, o.0, |a, b| a != b)
    }
    #[inline(always)]
    pub fn eq(self, o: Self) -> M {
        test(self.0, o.0, |a, b| a == b)
    }
    /// Lanes whose sign bit is set (-0.0 included).
    #[inline(always)]
    pub fn negative(self) -> M {
        let mut r = [0u64; LANES];
        for i in 0..LANES {
            r[i] = ((self.0[i].to_bits() as i64) >> 63) as u64;
        }
        M(r)
    }
    /// x^2 + y^2.
    #[inline(always)]
    pub fn hypot2(x: Self, y: Self) -> Self {
        x.mul_add(x, y * y)
    }
}

/// `[f(0), .., f(N - 1)]` as a loop (`array::from_fn` and `array::map` are not always inlined
/// into the engine's AVX2 entry, and then run as SSE2 calls).
#[inline(always)]
pub fn vecs<const N: usize>(f: impl Fn(usize) -> V) -> [V; N] {
    let mut r = [V::zero(); N];
    for (k, v) in r.iter_mut().enumerate() {
        *v = f(k);
    }
    r
}

/// Lane-wise `f` of two masks.
#[inline(always)]
fn bits2(a: [u64; LANES], b: [u64; LANES], f: impl Fn(u64, u64) -> u64) -> M {
    let mut r = [0u64; LANES];
    for i in 0..LANES {
        r[i] = f(a[i], b[i]);
    }
    M(r)
}

impl M {
    #[inline(always)]
    pub fn splat(b: bool) -> Self {
        M([if b { u64::MAX } else { 0 }; LANES])
    }
    /// Whether lane `i` is set.
    #[inline(always)]
    pub fn at(self, i: usize) -> bool {
        self.0[i] != 0
    }
    /// `a` where set, `b` elsewhere.
    #[inline(always)]
    pub fn select(self, a: V, b: V) -> V {
        let mut r = [0.0; LANES];
        for i in 0..LANES {
            r[i] = f64::from_bits((a.0[i].to_bits() & self.0[i]) | (b.0[i].to_bits() & !self.0[i]));
        }
        V(r)
    }
    #[inline(always)]
    pub fn any(self) -> bool {
        self.0.iter().fold(0, |a, &b| a | b) != 0
    }
    #[inline(always)]
    pub fn and(self, o: Self) -> Self {
        bits2(self.0, o.0, |a, b| a & b)
    }
    #[inline(always)]
    pub fn or(self, o: Self) -> Self {
        bits2(self.0, o.0, |a, b| a | b)
    }
    #[inline(always)]
    pub fn xor(self, o: Self) -> Self {
        bits2(self.0, o.0, |a, b| a ^ b)
    }
    #[inline(always)]
    pub fn not(self) -> Self {
        bits2(self.0, self.0, |a, _| !a)
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt, $tra:ident, $fa:ident) => {
        impl $tr for V {
            type Output = V;
            #[inline(always)]
            fn $f(self, o: V) -> V {
                V(each2(self.0, o.0, |a, b| a $op b))
            }
        }
        impl $tr<f64> for V {
            type Output = V;
            #[inline(always)]
            fn $f(self, o: f64) -> V {
                V(each(self.0, |a| a $op o))
            }
        }
        impl $tr<V> for f64 {
            type Output = V;
            #[inline(always)]
            fn $f(self, o: V) -> V {
                V(each(o.0, |b| self $op b))
            }
        }
        impl $tra for V {
            #[inline(always)]
            fn $fa(&mut self, o: V) {
                *self = *self $op o;
            }
        }
    };
}
lane_op!(Add, add, +, AddAssign, add_assign);
lane_op!(Sub, sub, -, SubAssign, sub_assign);
lane_op!(Mul, mul, *, MulAssign, mul_assign);
lane_op!(Div, div, /, DivAssign, div_assign);
impl Neg for V {
    type Output = V;
    #[inline(always)]
    fn neg(self) -> V {
        self.map(|a| -a)
    }
}

/// Horner's rule, highest coefficient first.
#[inline(always)]
fn poly(x: V, c: &[f64]) -> V {
    let mut p = V::splat(c[0]);
    for &k in &c[1..] {
        p = p.mul_add(x, V::splat(k));
    }
    p
}

/// Cephes `sin.c`: sin x = x + x^3 P(x^2), cos x = 1 - x^2/2 + x^4 Q(x^2) on [-pi/4, pi/4].
const SIN: [f64; 6] = [
    1.589_623_015_765_465_7e-10,
    -2.505_074_776_285_780_7e-8,
    2.755_731_362_138_572_5e-6,
    -1.984_126_982_958_953_9e-4,
    8.333_333_333_322_118_6e-3,
    -1.666_666_666_666_663_1e-1,
];
const COS: [f64; 6] = [
    -1.135_853_652_138_768_2e-11,
    2.087_570_084_197_473_2e-9,
    -2.755_731_417_929_673_9e-7,
    2.480_158_728_885_170_5e-5,
    -1.388_888_888_887_305_6e-3,
    4.166_666_666_666_659_3e-2,
];
/// pi/2 in three parts (Cody-Waite; Cephes' DP1..DP3 doubled), for |x| below ~1e8.
const PIO2: [f64; 3] = [
    1.570_796_251_296_997_070_31,
    7.549_789_415_861_596_353_36e-8,
    5.390_302_858_158_119_052_90e-15,
];

/// (sin x, cos x) per lane.
#[inline(always)]
pub fn sin_cos(x: V) -> (V, V) {
    let k = (x * (2.0 / PI)).round();
    let r = k.mul_add(
        V::splat(-PIO2[2]),
        k.mul_add(V::splat(-PIO2[1]), k.mul_add(V::splat(-PIO2[0]), x)),
    );
    let z = r * r;
    let s = (r * z).mul_add(poly(z, &SIN), r);
    let c = (z * z).mul_add(poly(z, &COS), 1.0 - 0.5 * z);
    // Quadrant k mod 4: (s, c), (c, -s), (-s, -c), (-c, s).
    let q = k - 4.0 * (k * 0.25).floor();
    let swap = q.eq(V::splat(1.0)).or(q.eq(V::splat(3.0)));
    let (sn, cs) = (swap.select(c, s), swap.select(s, c));
    let sin_neg = q.gt(V::splat(1.5));
    let cos_neg = q.eq(V::splat(1.0)).or(q.eq(V::splat(2.0)));
    (sin_neg.select(-sn, sn), cos_neg.select(-cs, cs))
}

/// Cephes `atan.c`: atan x = x + x^3 P(x^2) / Q(x^2) for |x| <= 0.66.
const ATAN_P: [f64; 5] = [
    -8.750_608_600_031_904e-1,
    -1.615_753_718_733_365_1e1,
    -7.500_855_792_314_705e1,
    -1.228_866_684_490_136_2e2,
    -6.485_021_904_942_025e1,
];
const ATAN_Q: [f64; 6] = [
    1.0,
    2.485_846_490_142_306_3e1,
    1.650_270_098_316_988_5e2,
    4.328_810_604_912_903e2,
    4.853_903_996_359_137e2,
    1.945_506_571_482_614e2,
];
/// tan(pi/8).
const TAN_PI_8: f64 = 0.414_213_562_373_095_03;

/// atan2(y, x) per lane in [-pi, pi], with libm's signs at zero (atan2(0, 0) = 0).
#[inline(always)]
pub fn atan2(y: V, x: V) -> V {
    let (ax, ay) = (x.abs(), y.abs());
    let (lo, hi) = (ax.min(ay), ax.max(ay));
    // t = lo / hi in [0, 1]; above tan(pi/8), atan t = pi/4 + atan((t - 1) / (t + 1)), i.e. of
    // (lo - hi) / (lo + hi): one division either way.
    let big = lo.gt(hi * TAN_PI_8);
    let num = big.select(lo - hi, lo);
    let den = big.select(lo + hi, hi);
    let u = den
        .eq(V::zero())
        .select(V::zero(), num / den.eq(V::zero()).select(V::splat(1.0), den));
    let z = u * u;
    let a = (u * z).mul_add(poly(z, &ATAN_P) / poly(z, &ATAN_Q), u);
    let a = big.select(a + FRAC_PI_4, a);
    let a = ay.gt(ax).select(FRAC_PI_2 - a, a);
    let a = x.negative().select(PI - a, a);
    a.copysign(y)
}

/// Cephes `log.c`: ln(1 + x) = x - x^2/2 + x^3 P(x) / Q(x) for 1 + x in [sqrt(1/2), sqrt(2)].
const LOG_P: [f64; 6] = [
    1.018_756_638_045_809_317_96e-4,
    4.974_949_949_767_470_014_25e-1,
    4.705_791_198_788_817_258_54e0,
    1.449_892_253_416_109_308_46e1,
    1.793_686_785_078_198_163_13e1,
    7.708_387_337_558_853_916_66e0,
];
const LOG_Q: [f64; 6] = [
    1.0,
    1.128_735_871_891_674_505_90e1,
    4.522_791_458_375_322_211_05e1,
    8.298_752_669_127_766_032_11e1,
    7.115_447_506_185_638_944_66e1,
    2.312_516_201_267_653_405_83e1,
];

/// Natural logarithm per lane, for positive finite normal arguments (the engine's Reynolds
/// numbers, floored at 1e5).
#[inline(always)]
pub fn ln(x: V) -> V {
    // x = m 2^e with m in [sqrt(1/2), sqrt(2)).
    let e = x.map(|v| ((v.to_bits() >> 52) & 0x7ff) as f64 - 1022.0);
    let m = x.map(|v| f64::from_bits((v.to_bits() & 0x000f_ffff_ffff_ffff) | 0x3fe0_0000_0000_0000));
    let small = m.lt(V::splat(std::f64::consts::FRAC_1_SQRT_2));
    let e = small.select(e - 1.0, e);
    let m = small.select(m + m, m) - 1.0;
    let z = m * m;
    let y = m * z * poly(m, &LOG_P) / poly(m, &LOG_Q);
    // ln x = e ln 2 + ln(1 + m), ln 2 in two parts.
    let y = y - e * 2.121_944_400_546_905_8e-4;
    let y = y - 0.5 * z;
    m + y + e * 0.693_359_375
}

/// Wrap an angle to (-pi, pi] per lane; an in-range angle is returned unchanged, as the scalar
/// `thrusters::wrap` does.
#[inline(always)]
pub fn wrap(a: V) -> V {
    let tau = 2.0 * PI;
    let w = a - tau * ((a + PI) / tau).floor();
    let w = w.le(V::splat(-PI)).select(w + tau, w);
    let w = w.gt(V::splat(PI)).select(w - tau, w);
    let inside = a.gt(V::splat(-PI)).and(a.le(V::splat(PI)));
    inside.select(a, w)
}

/// [`wrap`] for an angle within (-3 pi, 3 pi] (a difference or sum of two wrapped angles): at
/// most one turn added or taken away.
#[inline(always)]
pub fn wrap_near(a: V) -> V {
    let tau = 2.0 * PI;
    let w = a.gt(V::splat(PI)).select(a - tau, a);
    w.le(V::splat(-PI)).select(w + tau, w)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Units in the last place between two doubles of the same sign region.
    fn ulps(a: f64, b: f64) -> f64 {
        if a == b {
            return 0.0;
        }
        (a - b).abs() / (f64::EPSILON * a.abs().max(b.abs()).max(f64::MIN_POSITIVE))
    }

    /// A vector of `v`'s values repeated across the lanes.
    fn cyclic(v: &[f64]) -> V {
        V(std::array::from_fn(|i| v[i % v.len()]))
    }

    fn sweep(n: usize, lo: f64, hi: f64) -> impl Iterator<Item = V> {
        (0..n).map(move |k| {
            V(std::array::from_fn(|i| {
                lo + (hi - lo) * ((k * LANES + i) as f64 + 0.37) / (n * LANES) as f64
            }))
        })
    }

    #[test]
    fn sin_cos_is_within_two_ulp_of_libm() {
        let mut worst = 0.0f64;
        for x in sweep(50_000, -40.0, 40.0) {
            let (s, c) = sin_cos(x);
            for i in 0..LANES {
                let (rs, rc) = x.0[i].sin_cos();
                // Near a zero of sin or cos, count the error against the unit magnitude.
                worst = worst.max(ulps(s.0[i], rs).min((s.0[i] - rs).abs() / f64::EPSILON));
                worst = worst.max(ulps(c.0[i], rc).min((c.0[i] - rc).abs() / f64::EPSILON));
            }
        }
        assert!(worst <= 2.0, "worst {worst} ulp");
        let (s, c) = sin_cos(cyclic(&[0.0, -0.0, PI, -FRAC_PI_2]));
        assert_eq!((s.0[0], c.0[0]), (0.0, 1.0));
        assert!(s.0[1] == 0.0 && (s.0[2]).abs() < 2e-16 && (c.0[2] + 1.0).abs() < 2e-16);
        assert!((s.0[3] + 1.0).abs() < 2e-16 && c.0[3].abs() < 2e-16);
    }

    #[test]
    fn atan2_is_within_two_ulp_of_libm_in_every_quadrant() {
        let mut worst = 0.0f64;
        for a in sweep(50_000, -PI, PI) {
            for r in [1e-3, 1.0, 7.5e4] {
                let (s, c) = (a.map(f64::sin) * r, a.map(f64::cos) * r);
                let got = atan2(s, c);
                for i in 0..LANES {
                    worst = worst.max(ulps(got.0[i], s.0[i].atan2(c.0[i])));
                }
            }
        }
        assert!(worst <= 2.0, "worst {worst} ulp");
        let z = atan2(cyclic(&[0.0, -0.0, 0.0, -0.0]), cyclic(&[0.0, 0.0, -1.0, -1.0]));
        assert_eq!(z, cyclic(&[0.0, -0.0, PI, -PI]));
        assert!(z.0[1].is_sign_negative() && z.0[3] < 0.0);
        let axes = atan2(cyclic(&[1.0, -1.0, 0.0, 0.0]), cyclic(&[0.0, 0.0, 1.0, -2.0]));
        assert_eq!(axes, cyclic(&[FRAC_PI_2, -FRAC_PI_2, 0.0, PI]));
    }

    #[test]
    fn ln_is_within_two_ulp_of_libm() {
        let mut worst = 0.0f64;
        for x in sweep(50_000, 0.0, 60.0) {
            let x = x.map(f64::exp); // 1 .. 1e26
            let got = ln(x);
            for i in 0..LANES {
                worst = worst.max(ulps(got.0[i], x.0[i].ln()));
            }
        }
        assert!(worst <= 2.0, "worst {worst} ulp");
    }

    /// `f` against the scalar `thrusters::wrap` over [lo, hi]: within 1e-14 and in (-pi, pi];
    /// an in-range angle unchanged.
    fn matches_scalar_wrap(f: fn(V) -> V, lo: f64, hi: f64) {
        for a in sweep(20_000, lo, hi) {
            let w = f(a);
            for i in 0..LANES {
                let (x, got) = (a.0[i], w.0[i]);
                let r = crate::model::thrusters::wrap(x);
                assert!((got - r).abs() < 1e-14 && got > -PI && got <= PI, "{x} {got} {r}");
                assert!(!(x > -PI && x <= PI) || got == x, "{x} in range, gave {got}");
            }
        }
    }

    #[test]
    fn wrap_matches_the_scalar_wrap() {
        matches_scalar_wrap(wrap, -30.0, 30.0);
        matches_scalar_wrap(wrap_near, -3.0 * PI + 1e-9, 3.0 * PI);
    }
}
