"""Tests of the road profile C library (models/Road) through tests/c/road_profile_harness.c.

The harness is compiled once per module with gcc and driven by subprocess; see the
harness source for its command line.
"""

import functools
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest
import scipy.interpolate
import scipy.signal

ROOT = Path(__file__).resolve().parents[1]
HARNESS_SRC = ROOT / "tests" / "c" / "road_profile_harness.c"
CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror"]

DS = 0.05
SINGLE = dict(form="single", G=5e-6, p=2.5, n_co=0.005, ds=DS, length=12000, seed=1)
TWO = dict(form="two", G=2e-5, n0=0.1, p1=3.0, p2=2.0, n_co=0.01, ds=DS, length=12000, seed=2)
ISO_C = dict(form="iso", **{"class": 3}, n_co=0.01, ds=DS, length=12000, seed=3)
SMALL = dict(form="iso", **{"class": 4}, n_co=0.01, ds=DS, length=100, seed=12345)


# ---------------------------------------------------------------- reference spectra


def psd_ref(spec, n):
    """Independent implementation of the documented S(n) forms."""
    nn = np.maximum(np.asarray(n, float), spec.get("n_co", 0.0))
    if spec["form"] == "single":
        return spec["G"] * nn ** -spec["p"]
    if spec["form"] == "two":
        slope = np.where(nn <= spec["n0"], -spec["p1"], -spec["p2"])
        return spec["G"] * (nn / spec["n0"]) ** slope
    gd0 = 16e-6 * 4.0 ** (spec["class"] - 1)
    return gd0 * (nn / 0.1) ** -2.0


# ---------------------------------------------------------------- harness plumbing


@pytest.fixture(scope="module")
def harness(tmp_path_factory):
    exe = tmp_path_factory.mktemp("road_harness") / "road_profile_harness"
    cmd = ["gcc", *CFLAGS, "-o", str(exe), str(HARNESS_SRC), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, f"{' '.join(cmd)} failed:\n{res.stderr}"
    return Harness(exe)


def spec_args(spec):
    return [f"{k}={v}" for k, v in spec.items()]


def error_line(stderr):
    """The harness's 'error STATUS MESSAGE' line, checked to be the only non-stats line."""
    lines = [ln for ln in stderr.splitlines() if not ln.startswith("# stats")]
    assert len(lines) == 1, f"expected one error line, got {lines!r}"
    assert lines[0].startswith("error ")
    return lines[0]


def parse_values(text, columns):
    body = text.split("\n", 1)[1] if text.startswith("#") else text
    return np.array(body.split(), float).reshape(-1, columns)


def parse_header(text):
    first = text.split("\n", 1)[0]
    assert first.startswith("# ")
    return {k: float(v) for k, v in (w.split("=") for w in first[2:].split())}


class Harness:
    def __init__(self, exe):
        self.exe = str(exe)
        # generating and parsing a 2^18-point grid takes ~1 s: do it once per spec
        self._gen = functools.lru_cache(maxsize=None)(self._gen_uncached)
        self._gen_parsed = functools.lru_cache(maxsize=None)(self._parse_gen)

    def run(self, args, stdin=""):
        return subprocess.run([self.exe, *args], input=stdin, capture_output=True, text=True,
                              timeout=60)

    def _gen_uncached(self, key):
        res = self.run(["gen", *key])
        assert res.returncode == 0, res.stderr
        return res.stdout

    def gen_text(self, spec):
        return self._gen(tuple(spec_args(spec)))

    def _parse_gen(self, key):
        text = self._gen(key)
        values = parse_values(text, 3)
        values.setflags(write=False)
        return parse_header(text), *values.T

    def gen(self, spec):
        """Grid nodes: (header dict, h, dh, d2h), read-only arrays."""
        return self._gen_parsed(tuple(spec_args(spec)))

    def eval_lines(self, args, s):
        res = self.run(args, "\n".join(repr(float(x)) for x in s) + "\n")
        assert res.returncode == 0, res.stderr
        return res.stdout

    def eval(self, spec, s):
        h, dh, d2h = parse_values(self.eval_lines(["eval", *spec_args(spec)], s), 3).T
        return h, dh, d2h

    def psd(self, spec, n):
        res = self.run(["psd", *spec_args(spec)], "\n".join(repr(float(x)) for x in n))
        assert res.returncode == 0, res.stderr
        return np.array(res.stdout.split(), float)


def one_sided_spectrum(h, ds):
    """Amplitude-normalised rfft: PSD estimate 2 ds |H_k|^2 / N at n_k = k / (N ds)."""
    n_pts = len(h)
    big_h = np.fft.rfft(h)
    return np.fft.rfftfreq(n_pts, ds), big_h, 2.0 * ds * np.abs(big_h) ** 2 / n_pts


def test_amalgamation_has_no_external_symbols(tmp_path):
    """Two translation units that both #include road_profile.c link together, and one that
    uses a single function builds warning-free, as the FMU amalgamation needs."""
    lib = ROOT / "models" / "Road" / "road_profile.c"
    (tmp_path / "a.c").write_text(
        f'#include "{lib}"\nint a_ok(void) {{ return road_period(0) == 0.0; }}\n')
    (tmp_path / "b.c").write_text(
        f'#include "{lib}"\nint a_ok(void);\n'
        "int main(void) { return !(a_ok() && road_psd(0, 1.0) != road_psd(0, 1.0)); }\n")
    cmd = ["gcc", *CFLAGS, "-Wpedantic", "-o", str(tmp_path / "ab"),
           str(tmp_path / "a.c"), str(tmp_path / "b.c"), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert subprocess.run([str(tmp_path / "ab")]).returncode == 0


# ---------------------------------------------------------------- spectrum


def test_psd_forms(harness):
    n = np.array([1e-4, 0.004, 0.005, 0.01, 0.05, 0.1, 0.2, 1.0, 9.99])
    for spec in (SINGLE, TWO, ISO_C):
        np.testing.assert_allclose(harness.psd(spec, n), psd_ref(spec, n), rtol=1e-14)
    # ISO 8608 class C: Gd(0.1) = 256e-6 m^3; A..H step by a factor of 4
    for cls in range(1, 9):
        got = harness.psd(dict(form="iso", **{"class": cls}), [0.1])[0]
        assert got == pytest.approx(16e-6 * 4 ** (cls - 1), rel=1e-15)
    assert harness.psd(ISO_C, [0.1])[0] == pytest.approx(256e-6, rel=1e-15)
    # flat below the cut-off, continuous at the two-slope corner
    flat = harness.psd(SINGLE, [0.0, 0.001, 0.005])
    assert flat[0] == flat[1] == flat[2]
    corner = harness.psd(TWO, [0.1 * (1 - 1e-12), 0.1, 0.1 * (1 + 1e-12)])
    np.testing.assert_allclose(corner, TWO["G"], rtol=1e-10)


@pytest.mark.parametrize("spec", [SINGLE, TWO, ISO_C], ids=["single", "two", "iso"])
def test_periodogram_equals_requested_spectrum(harness, spec):
    hdr, h, _, _ = harness.gen(spec)
    n_pts = len(h)
    assert n_pts == 2 ** 18 and hdr["n"] == n_pts  # smallest 2^m with 2^m ds >= 12 km
    assert hdr["period"] == pytest.approx(n_pts * DS, rel=1e-15)
    n, big_h, est = one_sided_spectrum(h, DS)
    k = np.arange(1, n_pts // 2)
    # deterministic amplitudes: every bin is exactly the requested S(n_k)
    np.testing.assert_allclose(est[k], psd_ref(spec, n[k]), rtol=1e-9)
    # no DC and no Nyquist term
    scale = np.abs(big_h).max()
    assert abs(big_h[0]) < 1e-12 * scale and abs(big_h[-1]) < 1e-12 * scale


@pytest.mark.parametrize("spec", [SINGLE, TWO, ISO_C], ids=["single", "two", "iso"])
def test_welch_in_octave_bands(harness, spec):
    _, h, _, _ = harness.gen(spec)
    f, pxx = scipy.signal.welch(h, fs=1.0 / DS, nperseg=2 ** 13, window="hann", detrend=False)
    edges = [0.04 * 2 ** i for i in range(8)] + [9.5]
    for lo, hi in zip(edges[:-1], edges[1:]):
        band = (f >= lo) & (f < hi)
        ratio = pxx[band].mean() / psd_ref(spec, f[band]).mean()
        assert abs(ratio - 1) < 0.05, f"band {lo:.3g}..{hi:.3g} cycles/m: Welch/S = {ratio:.4f}"


@pytest.mark.parametrize("spec", [SINGLE, TWO, ISO_C], ids=["single", "two", "iso"])
def test_variance_is_parseval_sum(harness, spec):
    hdr, h, _, _ = harness.gen(spec)
    n_pts = len(h)
    dn = 1.0 / hdr["period"]
    amp = np.sqrt(2.0 * psd_ref(spec, np.arange(1, n_pts // 2) * dn) * dn)
    assert abs(h.mean()) < 1e-12 * h.std()
    assert np.mean(h ** 2) == pytest.approx(np.sum(amp ** 2) / 2, rel=1e-10)


# ---------------------------------------------------------------- derivatives and interpolation


def test_grid_derivatives_are_exact_spectral_derivatives(harness):
    _, h, dh, d2h = harness.gen(SINGLE)
    n, big_h, _ = one_sided_spectrum(h, DS)
    w = 2 * np.pi * n
    dh_ref = np.fft.irfft(1j * w * big_h, len(h))
    d2h_ref = np.fft.irfft(-(w ** 2) * big_h, len(h))
    assert np.abs(dh - dh_ref).max() < 1e-11 * np.abs(dh_ref).max()
    assert np.abs(d2h - d2h_ref).max() < 1e-11 * np.abs(d2h_ref).max()


def test_interpolant_is_exact_at_nodes(harness):
    _, h, dh, d2h = harness.gen(SINGLE)
    # j ds for j = 2^m is exact in binary, so s / ds lands exactly on the node
    j = np.array([0] + [2 ** m for m in range(17)])
    got = harness.eval(SINGLE, j * DS)
    for g, ref in zip(got, (h, dh, d2h)):
        assert np.array_equal(g, ref[j])
    # elsewhere j ds is off the node by up to an ulp of s (~2e-12 m), which moves the
    # values by that much times the next derivative
    j = np.random.default_rng(5).integers(0, len(h), 500)
    got = harness.eval(SINGLE, j * DS)
    for g, ref in zip(got, (h, dh, d2h)):
        assert np.abs(g - ref[j]).max() < 1e-10 * np.abs(ref).max()


def quintic_hermite_ref(grid, s, ds):
    """Independent quintic Hermite in basis-function form, for comparison with the C code."""
    h, dh, d2h = grid
    n_pts = len(h)
    x = np.mod(s, n_pts * ds) / ds
    i = np.floor(x).astype(int) % n_pts
    j = (i + 1) % n_pts
    t = x - np.floor(x)
    basis = [
        1 - 10 * t**3 + 15 * t**4 - 6 * t**5,  # h0
        t - 6 * t**3 + 8 * t**4 - 3 * t**5,  # h0' ds
        0.5 * t**2 * (1 - t) ** 3,  # h0'' ds^2
        10 * t**3 - 15 * t**4 + 6 * t**5,  # h1
        -4 * t**3 + 7 * t**4 - 3 * t**5,  # h1' ds
        0.5 * t**3 * (1 - t) ** 2,  # h1'' ds^2
    ]
    coef = [h[i], dh[i] * ds, d2h[i] * ds**2, h[j], dh[j] * ds, d2h[j] * ds**2]
    return sum(b * c for b, c in zip(basis, coef))


def test_off_grid_values_are_quintic_hermite(harness):
    grid = harness.gen(SINGLE)[1:]
    s = np.random.default_rng(6).uniform(0, len(grid[0]) * DS, 2000)
    h, _, _ = harness.eval(SINGLE, s)
    assert np.abs(h - quintic_hermite_ref(grid, s, DS)).max() < 1e-13 * grid[0].std()


def test_derivatives_match_finite_differences(harness):
    _, h_grid, dh_grid, d2h_grid = harness.gen(SINGLE)
    s = np.random.default_rng(7).uniform(0, len(h_grid) * DS, 400)
    delta = 1e-5
    h_m, dh_m, _ = harness.eval(SINGLE, s - delta)
    h_p, dh_p, _ = harness.eval(SINGLE, s + delta)
    _, dh, d2h = harness.eval(SINGLE, s)
    fd1 = (h_p - h_m) / (2 * delta)
    fd2 = (dh_p - dh_m) / (2 * delta)
    assert np.abs(fd1 - dh).max() < 1e-5 * dh_grid.std()
    assert np.abs(fd2 - d2h).max() < 1e-5 * d2h_grid.std()


def test_interpolant_is_c2_across_nodes(harness):
    _, h, dh, d2h = harness.gen(SINGLE)
    j = np.random.default_rng(8).integers(1, len(h) - 1, 300)
    eps = 1e-9
    left = harness.eval(SINGLE, j * DS - eps)
    right = harness.eval(SINGLE, j * DS + eps)
    for lv, rv, ref, jump in zip(left, right, (h, dh, d2h), (1e-9, 1e-7, 1e-6)):
        assert np.abs(lv - ref[j]).max() < jump * np.abs(ref).max()
        assert np.abs(rv - ref[j]).max() < jump * np.abs(ref).max()


@pytest.mark.parametrize("delay", [0.5 * DS, 0.0123, 7.77])
def test_delayed_evaluation_is_the_shifted_profile(harness, delay):
    """h(s - w) on the grid equals the band-limited profile shifted by w (phase factor)."""
    _, h, _, _ = harness.gen(SINGLE)
    n_pts = len(h)
    n, big_h, _ = one_sided_spectrum(h, DS)
    j = np.arange(0, n_pts, 5)
    exact = np.fft.irfft(big_h * np.exp(-2j * np.pi * n * delay), n_pts)[j]
    got, _, _ = harness.eval(SINGLE, j * DS - delay)
    # quintic interpolation error is dominated by the tiny near-Nyquist content
    assert np.abs(got - exact).max() < 3e-4 * h.std()
    assert np.sqrt(np.mean((got - exact) ** 2)) < 5e-5 * h.std()


def test_periodic_wrap_and_negative_distance(harness):
    hdr, h, _, _ = harness.gen(SINGLE)
    period = hdr["period"]
    s = np.random.default_rng(9).uniform(-period, period, 300)
    base = np.array(harness.eval(SINGLE, s))
    scale = np.abs(base).max(axis=1, keepdims=True)
    for shift in (period, -period, 3 * period, -7 * period):
        moved = np.array(harness.eval(SINGLE, s + shift))
        # only the rounding of s + shift separates the two
        assert np.all(np.abs(moved - base) < 1e-9 * scale)
    ends = harness.eval(SINGLE, [0.0, period, -period, 2 * period])
    for values in ends:
        assert np.all(values == values[0])
    neg = np.array(harness.eval(SINGLE, [-DS, -2.5 * DS]))
    pos = np.array(harness.eval(SINGLE, [period - DS, period - 2.5 * DS]))
    assert np.all(np.abs(neg - pos) < 1e-10 * scale)


def test_non_finite_distance_is_an_error(harness):
    out = harness.eval_lines(["eval", *spec_args(SMALL)], [math.nan, math.inf, -math.inf, 1.0])
    lines = out.splitlines()[1:]
    assert [ln.split()[:2] for ln in lines[:3]] == [["error", "5"]] * 3
    assert "distance nan m" in lines[0] and "allowed: finite" in lines[0]
    assert not lines[3].startswith("error")


# ---------------------------------------------------------------- determinism


def test_same_seed_is_bit_identical_and_seeds_differ(harness):
    text = harness.gen_text(SINGLE)
    again = harness.run(["gen", *spec_args(SINGLE)])
    assert again.returncode == 0 and again.stdout == text
    short = dict(SINGLE, length=3000)  # 2^16 points are enough for the correlations
    _, h1, dh1, _ = harness.gen(short)
    for seed in (2, -1, 2 ** 31 - 1, -(2 ** 31)):
        _, h2, dh2, _ = harness.gen(dict(short, seed=seed))
        assert not np.array_equal(h1, h2)
        # h has few effective degrees of freedom (steep spectrum), h' many
        assert abs(np.corrcoef(h1, h2)[0, 1]) < 0.3
        assert abs(np.corrcoef(dh1, dh2)[0, 1]) < 0.02


def test_golden_values_pin_prng_and_phases(harness):
    """Scenario results depend on this exact profile; a change to the PRNG or phase order fails."""
    _, h, dh, d2h = harness.gen(SMALL)
    assert len(h) == 2048
    golden = {
        0: (0.041946360060365083, -0.016262936012375759, 3.0320578617419467),
        1: (0.042422165295722743, -0.029701967518669894, -3.7687763230231743),
        998: (-0.016363572048015564, -0.070090579383219151, -0.71997177453976091),
        2047: (0.044767231932693823, -0.033272839579192623, -3.4886675377127894),
    }
    for j, ref in golden.items():
        got = (h[j], dh[j], d2h[j])
        for g, r, arr in zip(got, ref, (h, dh, d2h)):
            assert abs(g - r) < 1e-12 * np.abs(arr).max(), j


def splitmix64_uniforms(seed, count):
    """The library's phase draws: splitmix64 from state seed (as uint32), top 53 bits."""
    mask, state, out = 2 ** 64 - 1, seed & 0xFFFFFFFF, []
    for _ in range(count):
        state = (state + 0x9E3779B97F4A7C15) & mask
        z = state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & mask
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
        out.append(float((z ^ (z >> 31)) >> 11) * (1.0 / 9007199254740992.0))
    return out


def psd_libm(spec, n):
    """S(n) as the library computes it, with the same libm pow (math.pow) for the same rounding."""
    nn = max(n, spec.get("n_co", 0.0))
    if spec["form"] == "single":
        return spec["G"] * math.pow(nn, -spec["p"])
    if spec["form"] == "two":
        slope = -spec["p1"] if nn <= spec["n0"] else -spec["p2"]
        return spec["G"] * math.pow(nn / spec["n0"], slope)
    return math.ldexp(16e-6, 2 * (spec["class"] - 1)) * math.pow(nn / 0.1, -2.0)


def textbook_ifft(re, im):
    """Unscaled inverse radix-2 FFT: bit-reversal permutation, then spans 2, 4, ..., N, one
    stage at a time, each butterfly the library's IEEE operations (numpy, no fused multiply-add)
    with its twiddles (quarter-wave table of libm cos and sin)."""
    n = len(re)
    bits = n.bit_length() - 1
    rev = np.array([int(format(i, f"0{bits}b")[::-1], 2) for i in range(n)])
    re, im = re[rev].copy(), im[rev].copy()
    q = n // 4
    c = [math.cos(math.tau * j / n) if 2 * j <= q else math.sin(math.tau * (q - j) / n)
         for j in range(q + 1)]
    span = 2
    while span <= n:
        half = span // 2
        m = [k * (n // span) for k in range(half)]
        wr = np.array([c[j] if j <= q else -c[n // 2 - j] for j in m])
        wi = np.array([c[q - j] if j <= q else c[j - q] for j in m])
        r, i = re.reshape(-1, 2, half), im.reshape(-1, 2, half)  # views: [group, a | b, k]
        tr = r[:, 1] * wr - i[:, 1] * wi
        ti = r[:, 1] * wi + i[:, 1] * wr
        r[:, 1] = r[:, 0] - tr
        i[:, 1] = i[:, 0] - ti
        r[:, 0] = r[:, 0] + tr
        i[:, 0] = i[:, 0] + ti
        span *= 2
    return re, im


@pytest.mark.parametrize(
    "spec",
    [
        dict(SINGLE, length=100, seed=-3),  # 2^11 points: an odd number of stages, one block
        dict(TWO, n_co=0.0, length=400),  # 2^13: one stage wider than the block
        dict(ISO_C, length=1200, ds=0.04, seed=2 ** 31 - 1),  # 2^15: three wider stages
    ],
)
def test_grid_is_bit_identical_to_textbook_transform(harness, spec):
    """The grid is exactly the documented construction: phases k = 1, 2, ... from splitmix64,
    spectrum packed as in road_generate, and a plain radix-2 transform. However the library
    orders its butterflies, memory and loops, every output bit must be the same."""
    hdr, h, dh, d2h = harness.gen(spec)
    n, ds = int(hdr["n"]), spec["ds"]
    period = n * ds
    dn = 1.0 / period
    re1, im1, re2, im2 = (np.zeros(n) for _ in range(4))
    for k, u in enumerate(splitmix64_uniforms(spec["seed"], n // 2 - 1), start=1):
        nk = k / period
        amp = math.sqrt(2.0 * psd_libm(spec, nk) * dn)
        phi = math.tau * u
        w = math.tau * nk
        xr, xi = amp * math.cos(phi), amp * math.sin(phi)
        re1[k] = 0.5 * (1.0 - w) * xr
        im1[k] = 0.5 * (1.0 - w) * xi
        re1[n - k] = 0.5 * (1.0 + w) * xr
        im1[n - k] = -0.5 * (1.0 + w) * xi
        re2[k] = -w * w * xr
        im2[k] = -w * w * xi
    h_ref, dh_ref = textbook_ifft(re1, im1)
    d2h_ref, _ = textbook_ifft(re2, im2)
    for got, ref in ((h, h_ref), (dh, dh_ref), (d2h, d2h_ref)):
        assert got.tobytes() == ref.tobytes()


# ---------------------------------------------------------------- invalid specs


@pytest.mark.parametrize(
    "overrides, expected",
    [
        (dict(G=0.0), ["G = 0", "finite and > 0"]),
        (dict(G=-1e-6), ["G = -1e-06", "finite and > 0"]),
        (dict(G="inf"), ["G = inf", "finite"]),
        (dict(p="nan"), ["slope p = nan", "finite"]),
        (dict(n_co=-0.01), ["n_co = -0.01", ">= 0"]),
        (dict(ds=0.0), ["ds = 0 m", "> 0"]),
        (dict(ds=-0.05), ["ds = -0.05 m", "> 0"]),
        (dict(length=0.0), ["length = 0 m", "> 0"]),
        (dict(length="nan"), ["length = nan m", "finite"]),
        (dict(length=1e9), ["length = 1000000000 m", "2^26", "length <= 3355443.2"]),
        (dict(length=0.1), ["length = 0.1 m", "too short", "at least 4 grid points"]),
        (dict(form=7), ["form 7", "0 (single slope)"]),
        (dict(form="two", n0=0.0, p1=2, p2=2), ["n0 = 0", "> 0"]),
        (dict(form="two", n0=0.1, p1="inf", p2=2), ["p1 = inf", "finite"]),
        (dict(form="two", n0=0.1, p1=2, p2="nan"), ["p2 = nan", "finite"]),
        (dict(form="iso", **{"class": 0}), ["ISO 8608 class 0", "1..8"]),
        (dict(form="iso", **{"class": 9}), ["ISO 8608 class 9", "1..8"]),
        (dict(p=400.0, n_co=0.0), ["is not finite", "n = "]),
    ],
)
def test_invalid_spec_is_rejected_with_message(harness, overrides, expected):
    spec = {**SINGLE, "length": 100, **overrides}
    res = harness.run(["gen", *spec_args(spec)])
    assert res.returncode == 2, res.stderr
    msg = error_line(res.stderr)
    assert msg.startswith("error 1 road spec: ")
    for part in expected:
        assert part in msg, msg


def test_out_of_memory_is_reported_without_leaks(harness):
    ok = harness.run(["gen", *spec_args(SMALL)])
    allocs = int(ok.stderr.split("allocs=")[1].split()[0])
    assert allocs >= 2
    for k in range(1, allocs + 1):
        res = harness.run(["gen", *spec_args(SMALL), f"fail_alloc={k}"])
        assert res.returncode == 2, res.stderr  # 3 would mean a leak
        assert "out of memory" in error_line(res.stderr)


# ---------------------------------------------------------------- file mode


def write(tmp_path, text, name="road.csv", mode="w"):
    path = tmp_path / name
    with open(path, mode, newline="") as f:
        f.write(text)
    return path


def csv_eval(harness, path, s):
    """(header, list of output lines) for distances s on the file profile."""
    out = harness.eval_lines(["csv", str(path)], s)
    return parse_header(out), out.splitlines()[1:]


def measured_points(count=300, seed=10):
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.uniform(0.05, 0.4, count)) - 3.0  # uneven spacing, negative start
    y = 0.01 * np.sin(x) + rng.normal(0, 0.002, count)
    return x, y


def good_csv_text(x, y):
    lines = ["\ufeffdistance_m , height_m\r\n", "# measured profile\n", "\n"]
    for i, (a, b) in enumerate(zip(x, y)):
        if i % 50 == 7:
            lines.append("   # comment in the middle\n\n")
        sep = ["", " ", "\t "][i % 3]
        end = "\r\n" if i % 4 == 0 else "\n"
        lines.append(f"{sep}{float(a)!r}{sep},{sep}{float(b)!r}{sep}{end}")
    return "".join(lines).rstrip("\n")  # last line without newline


def test_csv_round_trip_and_natural_spline(harness, tmp_path):
    x, y = measured_points()
    path = write(tmp_path, good_csv_text(x, y), mode="w")
    hdr, lines = csv_eval(harness, path, x)
    assert hdr == {"first": x[0], "last": x[-1], "period": 0.0}
    vals = np.array([ln.split() for ln in lines], float)
    assert np.array_equal(vals[:, 0], y)  # points round-trip exactly
    # agrees with an independent natural cubic spline
    ref = scipy.interpolate.CubicSpline(x, y, bc_type="natural")
    s = np.random.default_rng(11).uniform(x[0], x[-1], 1000)
    _, lines = csv_eval(harness, path, s)
    vals = np.array([ln.split() for ln in lines], float)
    for nu in (0, 1, 2):
        want = ref(s, nu)
        assert np.abs(vals[:, nu] - want).max() < 1e-9 * np.abs(want).max()
    # natural ends
    _, lines = csv_eval(harness, path, [x[0], x[-1]])
    assert [float(ln.split()[2]) for ln in lines] == [0.0, 0.0]


def test_csv_spline_is_c1_and_c2_at_knots(harness, tmp_path):
    x, y = measured_points()
    path = write(tmp_path, good_csv_text(x, y))
    eps = 1e-8
    inner = x[1:-1]
    _, left = csv_eval(harness, path, inner - eps)
    _, right = csv_eval(harness, path, inner + eps)
    lv = np.array([ln.split() for ln in left], float)
    rv = np.array([ln.split() for ln in right], float)
    d2_scale = np.abs(lv[:, 2]).max()
    assert np.abs(lv[:, 1] - rv[:, 1]).max() < 1e-6 * np.abs(lv[:, 1]).max()
    assert np.abs(lv[:, 2] - rv[:, 2]).max() < 1e-5 * d2_scale


def test_csv_evaluation_outside_range_is_an_error(harness, tmp_path):
    path = write(tmp_path, "0, 0\n1, 0.1\n2, 0.0\n3, -0.1\n")
    _, lines = csv_eval(harness, path, [-0.001, 3.0001, math.nan, 0.0, 3.0])
    for ln in lines[:3]:
        assert ln.startswith("error 5 ")
        assert f"road file '{path}'" in ln and "covered range [0, 3] m" in ln
    assert "distance -0.001 m" in lines[0] and "distance 3.0001 m" in lines[1]
    assert [float(ln.split()[0]) for ln in lines[3:]] == [0.0, -0.1]


def test_csv_byte_order_mark_does_not_hide_first_point(harness, tmp_path):
    path = write(tmp_path, "\ufeff0.5,1\n1,2\n2,3\n4,4\n")
    hdr, lines = csv_eval(harness, path, [0.5])
    assert hdr["first"] == 0.5 and float(lines[0].split()[0]) == 1.0


BAD_CSV = [
    ("bad-number", "s,h\n0,0\n1,0.1\n1.5e,0.2\n3,0.3\n",
     ["line 4", "distance '1.5e' is not a number", "'1.5e,0.2'"]),
    ("trailing-junk", "0,0\n1,0.1\n2,  0.2x \n3,0.3\n", ["line 3", "height '0.2x' is not a number"]),
    ("one-column", "0,0\n1,0.1\n  2.0  \n3,0.3\n", ["line 3", "found 1 in '2.0'"]),
    ("three-columns", "0,0\n1,0.1\n2,0.2,7\n3,0.3\n", ["line 3", "found 3 in '2,0.2,7'"]),
    ("empty-field", "0,0\n1,\n2,0.2\n3,0.3\n", ["line 2", "height '' is not a number"]),
    ("second-header", "h1\nh2\n0,0\n1,0.1\n2,0.2\n3,0.3\n", ["line 2", "'h2'"]),
    ("repeated-distance", "0,0\n# c\n1,0.1\n1,0.2\n3,0.3\n",
     ["line 4", "distance 1 m is not greater than the previous 1 m (line 3)"]),
    ("decreasing-distance", "0,0\n2,0.1\n1.5,0.2\n3,0.3\n",
     ["line 3", "distance 1.5 m is not greater than the previous 2 m"]),
    ("too-few", "s,h\n0,0\n1,0.1\n# c\n2,0.2\n", ["3 data points", "at least 4"]),
    ("empty-file", "", ["0 data points", "at least 4"]),
    ("nan", "0,0\n1,nan\n2,0.2\n3,0.3\n", ["line 2", "height 'nan' is not a finite number"]),
    ("inf", "0,0\n1,0.1\ninf,0.2\n3,0.3\n", ["line 3", "distance 'inf' is not a finite number"]),
    ("overflow", "0,0\n1,1e999\n2,0.2\n3,0.3\n", ["line 2", "height '1e999' is not a finite number"]),
    ("long-line", "0,0\n1,0.1\n2,0.2\n3,0.3\n4," + "1" * 1100 + "\n",
     ["line 5", "longer than 1022 characters"]),
]


@pytest.mark.parametrize("text, expected", [pytest.param(t, e, id=i) for i, t, e in BAD_CSV])
def test_bad_csv_is_rejected_with_message(harness, tmp_path, text, expected):
    path = write(tmp_path, text)
    res = harness.run(["csv", str(path)])
    assert res.returncode == 2, res.stderr
    msg = error_line(res.stderr)
    assert msg.startswith(f"error 4 road file '{path}'")
    for part in expected:
        assert part in msg, msg


def test_unreadable_csv_names_path_and_reason(harness, tmp_path):
    missing = tmp_path / "nope" / "road.csv"
    res = harness.run(["csv", str(missing)])
    assert res.returncode == 2
    assert error_line(res.stderr) == (
        f"error 3 road file '{missing}': cannot open: No such file or directory")
    res = harness.run(["csv", str(tmp_path)])  # a directory opens but cannot be read
    assert res.returncode == 2
    msg = error_line(res.stderr)
    assert msg.startswith(f"error 3 road file '{tmp_path}': read error") and "Is a directory" in msg


def test_csv_out_of_memory_is_reported_without_leaks(harness, tmp_path):
    x, y = measured_points(count=600)  # enough rows to grow the point arrays twice
    path = write(tmp_path, good_csv_text(x, y))
    ok = harness.run(["csv", str(path)])
    allocs = int(ok.stderr.split("allocs=")[1].split()[0])
    assert allocs >= 8
    for k in range(1, allocs + 1):
        res = harness.run(["csv", str(path), f"fail_alloc={k}"])
        assert res.returncode == 2, res.stderr  # 3 would mean a leak
        assert "out of memory" in error_line(res.stderr)
