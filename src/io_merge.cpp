// orient — merging separate sensor streams (each with its own time stamps) into one series.
#include <cmath>
#include <limits>

#include "orient/errors.hpp"
#include "orient/sample.hpp"

namespace orient {

std::vector<ImuSample> mergeSensorStreams(std::span<const SensorReading> gyr,
                                          std::span<const SensorReading> acc,
                                          std::span<const SensorReading> mag,
                                          std::span<const std::string> names) {
  const std::span<const SensorReading> streams[3] = {gyr, acc, mag};
  static const char* const kDefault[3] = {"gyroscope", "accelerometer", "magnetometer"};
  for (std::size_t k = 0; k < 3; ++k) {
    const std::string name = k < names.size() ? names[k] : std::string(kDefault[k]);
    for (std::size_t i = 0; i < streams[k].size(); ++i) {
      const double t = streams[k][i].t;
      if (!std::isfinite(t))
        throw DataError(name, "reading " + std::to_string(i + 1) + ": non-finite time stamp");
      if (i > 0 && !(t > streams[k][i - 1].t))
        throw DataError(name, "reading " + std::to_string(i + 1) + ": time stamp " + std::to_string(t) +
                                  " is not after the previous one (" + std::to_string(streams[k][i - 1].t) +
                                  "); each sensor's readings must be in time order");
    }
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const Vec3<double> absent = Vec3<double>::Constant(nan);
  std::vector<ImuSample> out;
  out.reserve(gyr.size() + acc.size() + mag.size());
  std::size_t at[3] = {0, 0, 0};
  for (;;) {
    double t = std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k < 3; ++k)
      if (at[k] < streams[k].size()) t = std::min(t, streams[k][at[k]].t);
    if (!std::isfinite(t)) break;
    ImuSample s;
    s.t = t;
    s.has_mag = !mag.empty();
    Vec3<double>* dst[3] = {&s.gyr_body, &s.acc_body, &s.mag_body};
    for (std::size_t k = 0; k < 3; ++k) {
      if (at[k] < streams[k].size() && streams[k][at[k]].t == t) {
        *dst[k] = streams[k][at[k]++].v;
      } else {
        *dst[k] = absent;
      }
    }
    out.push_back(s);
  }
  return out;
}

}  // namespace orient
