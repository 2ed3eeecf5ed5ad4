// Tests of orient/analysis.hpp: Welch PSD scaling (sine, white noise, Parseval), histograms, statistics,
// still-phase detection and the noise-power reduction.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numbers>
#include <ostream>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "orient/analysis.hpp"

namespace {

using orient::Band;
using orient::Psd;
using orient::Segment;
using orient::WelchOptions;
using orient::Window;

constexpr double kPi = std::numbers::pi;

std::vector<double> whiteNoise(std::size_t n, double sigma, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> nd(0.0, sigma);
  std::vector<double> x(n);
  for (double& v : x) v = nd(rng);
  return x;
}

std::vector<double> sine(std::size_t n, double fs, double amp, double f0, double offset = 0.0) {
  std::vector<double> x(n);
  for (std::size_t i = 0; i < n; ++i) x[i] = offset + amp * std::sin(2.0 * kPi * f0 * i / fs + 0.3);
  return x;
}

double populationVariance(const std::vector<double>& x) {
  double m = 0.0;
  for (double v : x) m += v;
  m /= static_cast<double>(x.size());
  double s = 0.0;
  for (double v : x) s += (v - m) * (v - m);
  return s / static_cast<double>(x.size());
}

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// Expects `f` to throw std::invalid_argument whose message contains `needle`.
void expectInvalid(const std::function<void()>& f, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no exception thrown (expected one mentioning '" << needle << "')";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << "message: " << e.what();
  }
}

// ---- PSD -----------------------------------------------------------------------------------------

struct SineCase {
  double bin_offset;  // f0 = (100 + bin_offset)·df
  Window window;
};

// Printed by GoogleTest in test names and failures; without it GoogleTest dumps the struct's raw
// bytes, padding included (valgrind: use of uninitialised values).
void PrintTo(const SineCase& c, std::ostream* os) {
  *os << "bin_offset " << c.bin_offset << ", window " << static_cast<int>(c.window);
}

class SinePsd : public ::testing::TestWithParam<SineCase> {};

TEST_P(SinePsd, PeakAtF0AndIntegratedPowerIsHalfAmplitudeSquared) {
  const double fs = 100.0;
  const double amp = 2.0;
  WelchOptions opt;
  opt.window = GetParam().window;
  const double df = fs / static_cast<double>(opt.segment_length);
  const double f0 = (100.0 + GetParam().bin_offset) * df;
  // A DC offset too: it must be removed by the per-window detrending.
  const std::vector<double> x = sine(16384, fs, amp, f0, 5.0);
  const Psd psd = orient::welchPsd(x, fs, opt);

  ASSERT_EQ(psd.nfft, 1024u);
  ASSERT_EQ(psd.density.size(), 513u);
  EXPECT_DOUBLE_EQ(psd.resolutionHz(), df);
  const auto peak = std::max_element(psd.density.begin(), psd.density.end()) - psd.density.begin();
  EXPECT_NEAR(psd.freq_hz[static_cast<std::size_t>(peak)], f0, df * 1.0001);

  const double p_peak = orient::bandPower(psd, Band{f0 - 6.0 * df, f0 + 6.0 * df});
  EXPECT_NEAR(p_peak, amp * amp / 2.0, 0.05 * amp * amp / 2.0);
  // Nearly nothing outside the peak for the tapered windows (leakage), and no DC left.
  if (GetParam().window != Window::Rectangular) {
    EXPECT_LT(orient::bandPower(psd, Band{0.0, f0 - 8.0 * df}), 0.01 * amp * amp / 2.0);
  }
}

INSTANTIATE_TEST_SUITE_P(OnAndOffBin, SinePsd,
                         ::testing::Values(SineCase{0.0, Window::Hann}, SineCase{0.5, Window::Hann},
                                           SineCase{0.27, Window::Hann}, SineCase{0.5, Window::Hamming},
                                           SineCase{0.5, Window::Blackman},
                                           SineCase{0.0, Window::Rectangular}));

TEST(WelchPsd, WhiteNoiseIsFlatAtVarianceOverNyquist) {
  const double fs = 200.0;
  const double sigma = 0.3;
  const std::vector<double> x = whiteNoise(1 << 16, sigma, 42);
  const Psd psd = orient::welchPsd(x, fs);
  const double expected = sigma * sigma / (fs / 2.0);
  // Median across the interior bins (DC is detrended away, Nyquist is unpaired).
  std::vector<double> interior(psd.density.begin() + 1, psd.density.end() - 1);
  EXPECT_NEAR(median(interior), expected, 0.10 * expected);
  const double total = orient::bandPower(psd, Band{0.0, fs / 2.0});
  EXPECT_NEAR(total, sigma * sigma, 0.05 * sigma * sigma);
  EXPECT_NEAR(total, populationVariance(x), 0.03 * populationVariance(x));
  EXPECT_EQ(psd.n_windows, 127u);  // (65536 − 1024)/512 + 1 with 50 % overlap
  EXPECT_EQ(psd.n_windows_skipped, 0u);
}

TEST(WelchPsd, ParsevalExactWithRectangularSingleWindowEvenAndOdd) {
  for (std::size_t n : {256u, 301u}) {
    std::vector<double> x = whiteNoise(n, 1.5, 7);
    for (std::size_t i = 0; i < n; ++i) x[i] += 3.0 + 0.5 * std::sin(0.05 * i);
    WelchOptions opt;
    opt.window = Window::Rectangular;
    opt.segment_length = n;
    const Psd psd = orient::welchPsd(x, 50.0, opt);
    EXPECT_EQ(psd.density.size(), n / 2 + 1);
    EXPECT_NEAR(orient::bandPower(psd, Band{0.0, 25.0}), populationVariance(x), 1e-10);
  }
}

TEST(WelchPsd, SegmentLengthLongerThanSignalIsClamped) {
  const double fs = 123.4;
  const std::vector<double> x = whiteNoise(300, 1.0, 3);
  const Psd psd = orient::welchPsd(x, fs);  // default segment_length 1024 > 300
  EXPECT_EQ(psd.nfft, 300u);
  EXPECT_EQ(psd.n_windows, 1u);
  ASSERT_EQ(psd.freq_hz.size(), 151u);
  for (std::size_t k = 0; k < psd.freq_hz.size(); ++k) {
    EXPECT_DOUBLE_EQ(psd.freq_hz[k], static_cast<double>(k) * fs / 300.0);
  }
  EXPECT_DOUBLE_EQ(psd.freq_hz.back(), fs / 2.0);
  EXPECT_DOUBLE_EQ(psd.fs_hz, fs);
  for (double d : psd.density) EXPECT_TRUE(std::isfinite(d));
}

TEST(WelchPsd, OverlapControlsWindowCount) {
  const std::vector<double> x = whiteNoise(4096, 1.0, 5);
  WelchOptions opt;
  opt.segment_length = 1000;
  opt.overlap = 0.0;
  EXPECT_EQ(orient::welchPsd(x, 10.0, opt).n_windows, 4u);
  opt.overlap = 0.75;  // hop 250: 1 + (4096 − 1000)/250
  EXPECT_EQ(orient::welchPsd(x, 10.0, opt).n_windows, 13u);
}

TEST(WelchPsd, WindowsWithNaNAreSkipped) {
  std::vector<double> x = whiteNoise(4096, 1.0, 9);
  x[100] = std::numeric_limits<double>::quiet_NaN();
  WelchOptions opt;
  opt.segment_length = 512;
  opt.overlap = 0.0;
  const Psd psd = orient::welchPsd(x, 100.0, opt);
  EXPECT_EQ(psd.n_windows, 7u);
  EXPECT_EQ(psd.n_windows_skipped, 1u);
  for (double d : psd.density) EXPECT_TRUE(std::isfinite(d));
  std::vector<double> all_nan(600, std::numeric_limits<double>::quiet_NaN());
  expectInvalid([&] { (void)orient::welchPsd(all_nan, 100.0, opt); }, "non-finite");
}

TEST(WelchPsd, SegmentsVariantAveragesAcrossSegmentsAndUsesShortestLength) {
  const double fs = 100.0;
  const double sigma = 0.2;
  std::vector<double> x = whiteNoise(10000, sigma, 11);
  // Large motion outside the segments must not leak into the estimate.
  for (std::size_t i = 3000; i < 6000; ++i) x[i] += 10.0 * std::sin(2.0 * kPi * 3.0 * i / fs);
  const std::vector<Segment> segs{{0, 3000}, {6000, 6700}};
  const Psd psd = orient::welchPsd(x, fs, segs);
  EXPECT_EQ(psd.nfft, 700u);
  // 3000-sample segment: 1 + (3000 − 700)/350 = 7 windows; the 700-sample one: 1.
  EXPECT_EQ(psd.n_windows, 8u);
  EXPECT_NEAR(orient::bandPower(psd, Band{0.0, fs / 2.0}), sigma * sigma, 0.1 * sigma * sigma);
  expectInvalid([&] { (void)orient::welchPsd(x, fs, std::vector<Segment>{{9000, 10001}}); }, "outside");
  expectInvalid([&] { (void)orient::welchPsd(x, fs, std::vector<Segment>{}); }, "no segments");
}

TEST(WelchPsd, ConcurrentCallsAgreeWithSerial) {
  std::vector<std::vector<double>> xs;
  std::vector<Psd> serial;
  for (unsigned t = 0; t < 4; ++t) {
    xs.push_back(whiteNoise(2000 + 117 * t, 1.0, 100 + t));
    WelchOptions opt;
    opt.segment_length = 200 + 37 * t;
    serial.push_back(orient::welchPsd(xs.back(), 100.0, opt));
  }
  std::vector<Psd> parallel(4);
  std::vector<std::thread> threads;
  for (unsigned t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      WelchOptions opt;
      opt.segment_length = 200 + 37 * t;
      for (int rep = 0; rep < 20; ++rep) parallel[t] = orient::welchPsd(xs[t], 100.0, opt);
    });
  }
  for (auto& th : threads) th.join();
  for (unsigned t = 0; t < 4; ++t) EXPECT_EQ(parallel[t].density, serial[t].density);
}

TEST(WelchPsd, InvalidArgumentsThrowWithClearMessages) {
  const std::vector<double> empty;
  const std::vector<double> x = whiteNoise(100, 1.0, 1);
  expectInvalid([&] { (void)orient::welchPsd(empty, 100.0); }, "empty");
  expectInvalid([&] { (void)orient::welchPsd(std::vector<double>{1.0}, 100.0); }, "at least 2");
  expectInvalid([&] { (void)orient::welchPsd(x, 0.0); }, "sample rate");
  expectInvalid([&] { (void)orient::welchPsd(x, std::nan("")); }, "sample rate");
  WelchOptions opt;
  opt.overlap = 1.0;
  expectInvalid([&] { (void)orient::welchPsd(x, 100.0, opt); }, "overlap");
  opt.overlap = 0.5;
  opt.segment_length = 1;
  expectInvalid([&] { (void)orient::welchPsd(x, 100.0, opt); }, "segment_length");
}

TEST(BandPower, EdgesAndErrors) {
  const std::vector<double> x = whiteNoise(4096, 1.0, 2);
  const Psd psd = orient::welchPsd(x, 100.0);
  const double df = psd.resolutionHz();
  // A band exactly one bin wide (edges on bin frequencies) holds that bin only.
  EXPECT_NEAR(orient::bandPower(psd, Band{10 * df, 10 * df}), psd.density[10] * df, 1e-15);
  // Default band: 1 Hz .. Nyquist, i.e. the total minus the bins below 1 Hz.
  double below = 0.0;
  for (std::size_t k = 0; psd.freq_hz[k] < 1.0; ++k) below += psd.density[k] * df;
  EXPECT_NEAR(orient::bandPower(psd), orient::bandPower(psd, Band{0.0, 50.0}) - below, 1e-12);
  expectInvalid([&] { (void)orient::bandPower(psd, Band{10.0, 5.0}); }, "invalid band");
  expectInvalid([&] { (void)orient::bandPower(psd, Band{10.1 * df, 10.2 * df}); }, "no PSD bin");
  expectInvalid([&] { (void)orient::bandPower(Psd{}, Band{}); }, "empty");
}

TEST(ToDb, TenLog10) {
  EXPECT_DOUBLE_EQ(orient::toDb(100.0), 20.0);
  EXPECT_DOUBLE_EQ(orient::toDb(0.5), 10.0 * std::log10(0.5));
  EXPECT_TRUE(std::isinf(orient::toDb(0.0)));
  const std::vector<double> p{1.0, 10.0, 1e-3};
  const std::vector<double> db = orient::toDb(p);
  ASSERT_EQ(db.size(), 3u);
  EXPECT_NEAR(db[0], 0.0, 1e-12);
  EXPECT_NEAR(db[1], 10.0, 1e-12);
  EXPECT_NEAR(db[2], -30.0, 1e-12);
}

// ---- noise-power reduction ------------------------------------------------------------------------

TEST(NoiseReduction, ScaledNoiseIsTwentyDb) {
  const std::vector<double> raw = whiteNoise(20000, 0.05, 21);
  std::vector<double> filtered(raw.size());
  for (std::size_t i = 0; i < raw.size(); ++i) filtered[i] = 0.1 * raw[i] + 0.3;  // offset is detrended
  EXPECT_NEAR(orient::noisePowerReductionDb(raw, filtered, 100.0), 20.0, 0.5);
}

TEST(NoiseReduction, MovingAverageOfFourIsSixDbOverFullBand) {
  // A 4-tap moving average divides the total power of white noise by 4 (−6.02 dB).
  const std::vector<double> raw = whiteNoise(1 << 16, 1.0, 22);
  std::vector<double> filtered(raw.size());
  for (std::size_t i = 0; i < raw.size(); ++i) {
    double s = 0.0;
    for (std::size_t j = 0; j < 4; ++j) s += raw[i >= j ? i - j : 0];
    filtered[i] = s / 4.0;
  }
  const double db = orient::noisePowerReductionDb(raw, filtered, 100.0, Band{0.0, 50.0});
  EXPECT_NEAR(db, 10.0 * std::log10(4.0), 0.3);
  // Above its first zero (25 Hz) the moving average removes much more.
  EXPECT_GT(orient::noisePowerReductionDb(raw, filtered, 100.0, Band{20.0, 50.0}), 12.0);
}

TEST(NoiseReduction, SegmentsVariantIgnoresMotionOutsideSegments) {
  const double fs = 100.0;
  const std::vector<double> noise = whiteNoise(12000, 0.02, 23);
  std::vector<double> raw(noise.size());
  std::vector<double> filtered(noise.size());
  for (std::size_t i = 0; i < noise.size(); ++i) {
    const bool moving = i >= 4000 && i < 8000;
    const double motion = moving ? 1.0 * std::sin(2.0 * kPi * 3.0 * i / fs) : 0.0;
    raw[i] = motion + noise[i];
    filtered[i] = motion + 0.1 * noise[i];
  }
  const std::vector<Segment> still{{0, 4000}, {8000, 12000}};
  EXPECT_NEAR(orient::noisePowerReductionDb(raw, filtered, fs, still), 20.0, 0.5);
  // On the whole signal, the (unchanged) motion dominates both band powers.
  EXPECT_LT(orient::noisePowerReductionDb(raw, filtered, fs), 1.0);
  expectInvalid([&] { (void)orient::noisePowerReductionDb(raw, std::vector<double>(10, 0.0), fs); },
                "differ");
  expectInvalid([&] { (void)orient::noisePowerReductionDb({}, {}, fs); }, "empty");
}

// ---- histogram and statistics ----------------------------------------------------------------------

TEST(Histogram, CountsSumToFiniteSamplesAndNonFiniteCountedApart) {
  std::vector<double> x = whiteNoise(5000, 2.0, 31);
  x[10] = std::numeric_limits<double>::quiet_NaN();
  x[20] = std::numeric_limits<double>::infinity();
  x[30] = -std::numeric_limits<double>::infinity();
  const orient::Histogram h = orient::histogram(x, 40);
  ASSERT_EQ(h.counts.size(), 40u);
  ASSERT_EQ(h.edges.size(), 41u);
  std::size_t sum = 0;
  for (auto c : h.counts) sum += c;
  EXPECT_EQ(sum, 4997u);
  EXPECT_EQ(h.n_finite, 4997u);
  EXPECT_EQ(h.n_nonfinite, 3u);
  EXPECT_EQ(h.n_below + h.n_above, 0u);
  double integral = 0.0;
  for (std::size_t i = 0; i < 40; ++i) integral += h.density[i] * (h.edges[i + 1] - h.edges[i]);
  EXPECT_NEAR(integral, 1.0, 1e-12);
  // The extremes land in the first and last bins.
  EXPECT_GT(h.counts.front(), 0u);
  EXPECT_GT(h.counts.back(), 0u);
  // Gaussian: the density near 0 is about 1/(σ√(2π)).
  const double peak = *std::max_element(h.density.begin(), h.density.end());
  EXPECT_NEAR(peak, 1.0 / (2.0 * std::sqrt(2.0 * kPi)), 0.15 / (2.0 * std::sqrt(2.0 * kPi)));
}

TEST(Histogram, ExplicitRangeCountsOutsideApart) {
  const std::vector<double> x{-2.0, -1.0, -0.5, 0.0, 0.25, 0.999, 1.0, 3.0, std::nan("")};
  const orient::Histogram h = orient::histogram(x, 4, std::make_pair(-1.0, 1.0));
  EXPECT_EQ(h.edges, (std::vector<double>{-1.0, -0.5, 0.0, 0.5, 1.0}));
  EXPECT_EQ(h.counts, (std::vector<std::size_t>{1, 1, 2, 2}));  // last bin closed at 1.0
  EXPECT_EQ(h.n_below, 1u);
  EXPECT_EQ(h.n_above, 1u);
  EXPECT_EQ(h.n_finite, 8u);
  EXPECT_EQ(h.n_nonfinite, 1u);
  EXPECT_NEAR(h.density[2], 2.0 / (6.0 * 0.5), 1e-12);
}

TEST(Histogram, ConstantSignalAndErrors) {
  const orient::Histogram h = orient::histogram(std::vector<double>(10, 4.0), 5);
  EXPECT_DOUBLE_EQ(h.edges.front(), 3.5);
  EXPECT_DOUBLE_EQ(h.edges.back(), 4.5);
  EXPECT_EQ(h.counts[2], 10u);
  expectInvalid([] { (void)orient::histogram(std::vector<double>{}, 5); }, "empty");
  expectInvalid([] { (void)orient::histogram(std::vector<double>{1.0}, 0); }, "bins");
  expectInvalid([] { (void)orient::histogram(std::vector<double>{std::nan("")}, 3); }, "no finite");
  expectInvalid([] { (void)orient::histogram(std::vector<double>{1.0}, 3, std::make_pair(1.0, 1.0)); },
                "range");
}

TEST(Stats, KnownValuesIgnoringNonFinite) {
  const std::vector<double> x{1.0, 2.0, std::nan(""), 3.0, 4.0};
  const orient::Stats s = orient::computeStats(x);
  EXPECT_EQ(s.n, 4u);
  EXPECT_EQ(s.n_nonfinite, 1u);
  EXPECT_DOUBLE_EQ(s.mean, 2.5);
  EXPECT_NEAR(s.std, std::sqrt(1.25), 1e-15);
  EXPECT_NEAR(s.rms, std::sqrt(7.5), 1e-15);
  EXPECT_DOUBLE_EQ(s.min, 1.0);
  EXPECT_DOUBLE_EQ(s.max, 4.0);
  // Large offset (gravity-like) does not destroy the standard deviation.
  std::vector<double> g(1000);
  for (std::size_t i = 0; i < g.size(); ++i) g[i] = 1e4 + (i % 2 ? 1e-3 : -1e-3);
  EXPECT_NEAR(orient::computeStats(g).std, 1e-3, 1e-9);
  expectInvalid([] { (void)orient::computeStats(std::vector<double>{}); }, "empty");
  EXPECT_TRUE(std::isnan(orient::computeStats(std::vector<double>{std::nan("")}).mean));
}

// ---- still segments -------------------------------------------------------------------------------

struct Imu {
  Eigen::MatrixX3d gyr, acc;
};

// 12 s at 100 Hz; rest in [2, 5) s and [7, 10.5) s, motion elsewhere; a gyro bias of 2 °/s on each
// axis (3.46 °/s in norm).
Imu twoRestPhases(double fs) {
  const auto n = static_cast<Eigen::Index>(12.0 * fs);
  Imu imu{Eigen::MatrixX3d(n, 3), Eigen::MatrixX3d(n, 3)};
  std::mt19937 rng(77);
  std::normal_distribution<double> ng(0.0, 0.004);
  std::normal_distribution<double> na(0.0, 0.03);
  const Eigen::Vector3d bias = Eigen::Vector3d(1.0, -1.0, 1.0) * (2.0 * kPi / 180.0);
  const Eigen::Vector3d gravity(0.3, -0.2, 9.80);
  for (Eigen::Index i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / fs;
    const bool rest = (t >= 2.0 && t < 5.0) || (t >= 7.0 && t < 10.5);
    Eigen::Vector3d w = bias;
    Eigen::Vector3d a = gravity;
    if (!rest) {
      w += Eigen::Vector3d(0.8 * std::sin(2 * kPi * 1.1 * t), 0.5 * std::sin(2 * kPi * 0.7 * t + 1.0),
                           0.6 * std::cos(2 * kPi * 1.3 * t));
      a += Eigen::Vector3d(1.5 * std::sin(2 * kPi * 0.9 * t + 0.5), 1.0 * std::cos(2 * kPi * 1.7 * t),
                           0.8 * std::sin(2 * kPi * 2.1 * t));
    }
    for (int k = 0; k < 3; ++k) {
      imu.gyr(i, k) = w(k) + ng(rng);
      imu.acc(i, k) = a(k) + na(rng);
    }
  }
  return imu;
}

TEST(StillSegments, FindsTwoRestPhasesWithGyroBias) {
  const double fs = 100.0;
  const Imu imu = twoRestPhases(fs);
  const std::vector<Segment> segs = orient::findStillSegments(imu.gyr, imu.acc, fs);
  ASSERT_EQ(segs.size(), 2u);
  const double tol = 0.2 * fs;
  EXPECT_NEAR(static_cast<double>(segs[0].begin), 2.0 * fs, tol);
  EXPECT_NEAR(static_cast<double>(segs[0].end), 5.0 * fs, tol);
  EXPECT_NEAR(static_cast<double>(segs[1].begin), 7.0 * fs, tol);
  EXPECT_NEAR(static_cast<double>(segs[1].end), 10.5 * fs, tol);
}

TEST(StillSegments, MinDurationAndNonFiniteSplit) {
  const double fs = 100.0;
  Imu imu = twoRestPhases(fs);
  orient::StillOptions opt;
  opt.min_duration_s = 3.2;  // only the 3.5 s phase survives
  std::vector<Segment> segs = orient::findStillSegments(imu.gyr, imu.acc, fs, opt);
  ASSERT_EQ(segs.size(), 1u);
  EXPECT_NEAR(static_cast<double>(segs[0].begin), 700.0, 20.0);
  // A NaN in the middle of the first rest splits it; both halves (≥1 s) are kept.
  imu.gyr(350, 1) = std::numeric_limits<double>::quiet_NaN();
  segs = orient::findStillSegments(imu.gyr, imu.acc, fs);
  ASSERT_EQ(segs.size(), 3u);
  EXPECT_LE(segs[0].end, 350u);
  EXPECT_GT(segs[1].begin, 350u);
}

TEST(StillSegments, ConstantRateRotationIsNotStill) {
  const double fs = 100.0;
  const Eigen::Index n = 500;
  // Yaw at a constant 10 °/s: gyro spread and |acc| do not change, only the mean rate betrays it.
  Eigen::MatrixX3d gyr = Eigen::MatrixX3d::Zero(n, 3);
  gyr.col(2).setConstant(10.0 * kPi / 180.0);
  Eigen::MatrixX3d acc = Eigen::MatrixX3d::Zero(n, 3);
  acc.col(2).setConstant(9.81);
  EXPECT_TRUE(orient::findStillSegments(gyr, acc, fs).empty());
  // The same at 3 °/s is a bias and is still.
  gyr.col(2).setConstant(3.0 * kPi / 180.0);
  const auto segs = orient::findStillSegments(gyr, acc, fs);
  ASSERT_EQ(segs.size(), 1u);
  EXPECT_EQ(segs[0], (Segment{0, static_cast<std::size_t>(n)}));
}

TEST(StillSegments, InvalidArguments) {
  const Eigen::MatrixX3d empty(0, 3);
  const Eigen::MatrixX3d ten = Eigen::MatrixX3d::Zero(10, 3);
  const Eigen::MatrixX3d five = Eigen::MatrixX3d::Zero(5, 3);
  expectInvalid([&] { (void)orient::findStillSegments(empty, empty, 100.0); }, "empty");
  expectInvalid([&] { (void)orient::findStillSegments(ten, five, 100.0); }, "differ");
  expectInvalid([&] { (void)orient::findStillSegments(ten, ten, -1.0); }, "sample rate");
  orient::StillOptions opt;
  opt.window_s = 0.0;
  expectInvalid([&] { (void)orient::findStillSegments(ten, ten, 100.0, opt); }, "options");
}

// ---- compareAxis ------------------------------------------------------------------------------------

TEST(CompareAxis, OnSegmentsAndWholeSignal) {
  const double fs = 100.0;
  const std::vector<double> noise = whiteNoise(6000, 0.05, 41);
  std::vector<double> raw(noise.size());
  std::vector<double> filtered(noise.size());
  for (std::size_t i = 0; i < noise.size(); ++i) {
    raw[i] = 0.02 + noise[i];
    filtered[i] = 0.02 + 0.1 * noise[i];
  }
  const std::vector<Segment> segs{{100, 2100}, {3000, 5500}};
  orient::CompareOptions opt;
  opt.histogram_bins = 30;
  const orient::AxisComparison c = orient::compareAxis(raw, filtered, fs, opt, segs);
  EXPECT_EQ(c.raw.n, 4500u);
  EXPECT_EQ(c.filtered.n, 4500u);
  EXPECT_NEAR(c.raw.std, 0.05, 0.005);
  EXPECT_NEAR(c.filtered.std, 0.005, 0.0005);
  EXPECT_NEAR(c.raw.mean, 0.02, 0.005);
  EXPECT_NEAR(c.noise_reduction_db, 20.0, 0.5);
  EXPECT_DOUBLE_EQ(c.noise_reduction_db, orient::noisePowerReductionDb(raw, filtered, fs, segs));
  EXPECT_EQ(c.psd_raw.nfft, 1024u);
  EXPECT_EQ(c.psd_raw.freq_hz, c.psd_filtered.freq_hz);
  // Common histogram range, counts add up, filtered concentrated in fewer bins.
  EXPECT_EQ(c.hist_raw.edges, c.hist_filtered.edges);
  std::size_t sr = 0, sf = 0, nz_r = 0, nz_f = 0;
  for (std::size_t i = 0; i < 30; ++i) {
    sr += c.hist_raw.counts[i];
    sf += c.hist_filtered.counts[i];
    nz_r += c.hist_raw.counts[i] > 0;
    nz_f += c.hist_filtered.counts[i] > 0;
  }
  EXPECT_EQ(sr, 4500u);
  EXPECT_EQ(sf, 4500u);
  EXPECT_LT(nz_f * 3, nz_r);

  const orient::AxisComparison w = orient::compareAxis(raw, filtered, fs);
  EXPECT_EQ(w.raw.n, 6000u);
  EXPECT_EQ(w.hist_raw.counts.size(), 64u);
  EXPECT_NEAR(w.noise_reduction_db, 20.0, 0.5);
  expectInvalid([&] { (void)orient::compareAxis(raw, std::vector<double>(5, 0.0), fs); }, "differ");
  expectInvalid([&] { (void)orient::compareAxis({}, {}, fs); }, "empty");
}

}  // namespace
