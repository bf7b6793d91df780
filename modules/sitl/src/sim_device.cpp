// The sim:// device string (what the simulated autopilot and camera are told to do): in a
// file of its own so that a program parsing it links no simulator.
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "tcmpc/sitl/sitl.h"

namespace tcmpc::sitl {
namespace {

double number(const std::string& key, const std::string& v) {
  try {
    size_t n = 0;
    const double x = std::stod(v, &n);
    if (n == v.size() && std::isfinite(x) && x >= 0.0) return x;
  } catch (...) {
  }
  throw std::invalid_argument("sim:// " + key + "=" + v + ": must be a number >= 0 (seconds)");
}

/// camera_delay=A,B in ms into b (s); a single value A is A,A.
void parseCameraDelay(const std::string& value, Behaviour* b) {
  const size_t comma = value.find(',');
  const auto ms = [&](const std::string& v) {
    try {
      size_t n = 0;
      const double x = std::stod(v, &n);
      if (n == v.size() && std::isfinite(x) && x >= 0.0 && x <= 1000.0) return x * 1e-3;
    } catch (...) {
    }
    throw std::invalid_argument("sim:// camera_delay=" + value +
                                ": expected MIN,MAX in ms, 0 <= MIN <= MAX <= 1000");
  };
  b->delay_min_s = ms(value.substr(0, comma));
  b->delay_max_s = comma == std::string::npos ? b->delay_min_s : ms(value.substr(comma + 1));
  if (b->delay_max_s < b->delay_min_s)
    throw std::invalid_argument("sim:// camera_delay=" + value + ": needs MIN <= MAX");
}

}  // namespace

Behaviour parseSimDevice(const std::string& device) {
  if (!isSimDevice(device)) throw std::invalid_argument(device + ": not a sim:// device");
  Behaviour b;
  std::string rest = device.substr(6);
  if (rest.empty()) return b;
  if (rest[0] != '?')
    throw std::invalid_argument(device + ": expected sim:// or sim://?key=value&... (keys: " +
                                "silent_after, reject_offboard, garbage, pilot_offboard, " +
                                "camera_stall, camera_delay, autopilot_log)");
  std::istringstream is(rest.substr(1));
  std::string item;
  while (std::getline(is, item, '&')) {
    const size_t eq = item.find('=');
    const std::string key = item.substr(0, eq);
    const std::string value = eq == std::string::npos ? "" : item.substr(eq + 1);
    if (key == "silent_after") {
      b.silent_after_s = number(key, value);
    } else if (key == "reject_offboard") {
      b.reject_offboard = value != "0";
    } else if (key == "garbage") {
      b.garbage = value != "0";
    } else if (key == "pilot_offboard") {
      b.pilot_offboard_s = number(key, value);
    } else if (key == "camera_stall") {
      const size_t comma = value.find(',');
      if (comma == std::string::npos)
        throw std::invalid_argument("sim:// camera_stall=" + value + ": expected FROM,TO in s");
      b.stall_from_s = number(key, value.substr(0, comma));
      b.stall_to_s = number(key, value.substr(comma + 1));
      if (!(b.stall_to_s > b.stall_from_s))
        throw std::invalid_argument("sim:// camera_stall=" + value + ": needs FROM < TO");
    } else if (key == "camera_delay") {
      parseCameraDelay(value, &b);
    } else if (key == "autopilot_log") {
      if (value.empty()) throw std::invalid_argument("sim:// autopilot_log=: needs a file path");
      b.autopilot_log = value;
    } else {
      throw std::invalid_argument("sim:// " + key +
                                  ": unknown key (silent_after, reject_offboard, garbage, "
                                  "pilot_offboard, camera_stall, camera_delay, autopilot_log)");
    }
  }
  return b;
}

}  // namespace tcmpc::sitl
