#include "tcmpc/runner/records.h"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <sstream>
#include <stdexcept>

#include "tcmpc/pipeline/mission.h"

namespace tcmpc::runner {
namespace {

/// Appends printf-formatted text to a cell.
void put(std::string* out, const char* format, double v) {
  char buf[48];
  std::snprintf(buf, sizeof buf, format, v);
  *out += buf;
}
void put(std::string* out, int v) { *out += std::to_string(v); }
void g9(std::string* out, double v) { put(out, "%.9g", v); }
void f6(std::string* out, double v) { put(out, "%.6f", v); }

using Row = const StepRow&;
using Out = std::string*;

void frameColumns(std::vector<StepColumn>* c) {
  c->insert(c->end(), {
    {"t", "s", "capture time of the frame, from the run start",
     [](Row x, Out o) { f6(o, x.r.t); }},
    {"frame", "", "frame number, from 0", [](Row x, Out o) { put(o, x.r.frame); }},
    {"detected", "", "1: a valid measurement of q was made", [](Row x, Out o) { put(o, x.r.detected); }},
    {"predicted", "", "1: the command came from the filter's prediction",
     [](Row x, Out o) { put(o, x.r.predicted); }},
    {"servoing", "", "1: an error was available and the controller ran",
     [](Row x, Out o) { put(o, x.r.servoing); }},
    {"hover", "", "1: the command is hover (zero) because there was no error",
     [](Row x, Out o) { put(o, x.r.hover); }},
    {"q_xn", "m", "feature x_n used", [](Row x, Out o) { g9(o, x.r.q[0]); }},
    {"q_yn", "m", "feature y_n used", [](Row x, Out o) { g9(o, x.r.q[1]); }},
    {"q_an", "m", "feature a_n used", [](Row x, Out o) { g9(o, x.r.q[2]); }},
    {"q_theta", "rad", "feature theta used", [](Row x, Out o) { g9(o, x.r.q[3]); }},
    {"e_xn", "m", "error q - q*, x_n", [](Row x, Out o) { g9(o, x.r.e[0]); }},
    {"e_yn", "m", "error, y_n", [](Row x, Out o) { g9(o, x.r.e[1]); }},
    {"e_an", "m", "error, a_n", [](Row x, Out o) { g9(o, x.r.e[2]); }},
    {"e_theta", "rad", "error, theta", [](Row x, Out o) { g9(o, x.r.e[3]); }},
    {"e_norm", "", "|e|", [](Row x, Out o) { g9(o, x.r.e_norm); }},
  });
}

// The command as sent, exactly (17 digits): a MAVLink setpoint is its float32, which 9
// digits do not always decide.
void commandColumns(std::vector<StepColumn>* c) {
  c->insert(c->end(), {
    {"u_vx", "m/s", "command sent (after the limiter), forward", [](Row x, Out o) { put(o, "%.17g", x.r.u[0]); }},
    {"u_vy", "m/s", "command sent, right", [](Row x, Out o) { put(o, "%.17g", x.r.u[1]); }},
    {"u_vz", "m/s", "command sent, down", [](Row x, Out o) { put(o, "%.17g", x.r.u[2]); }},
    {"u_wz", "rad/s", "command sent, yaw rate", [](Row x, Out o) { put(o, "%.17g", x.r.u[3]); }},
    {"u_raw_vx", "m/s", "controller output (before the limiter), forward",
     [](Row x, Out o) { g9(o, x.r.u_raw[0]); }},
    {"u_raw_vy", "m/s", "controller output, right", [](Row x, Out o) { g9(o, x.r.u_raw[1]); }},
    {"u_raw_vz", "m/s", "controller output, down", [](Row x, Out o) { g9(o, x.r.u_raw[2]); }},
    {"u_raw_wz", "rad/s", "controller output, yaw rate", [](Row x, Out o) { g9(o, x.r.u_raw[3]); }},
    {"limited", "", "1: the safety limiter reduced the command", [](Row x, Out o) { put(o, x.r.limited); }},
    {"z_xn", "m", "measured x_n (empty: no measurement)",
     [](Row x, Out o) { if (x.r.detected) g9(o, x.r.z[0]); }},
    {"z_yn", "m", "measured y_n", [](Row x, Out o) { if (x.r.detected) g9(o, x.r.z[1]); }},
    {"z_an", "m", "measured a_n", [](Row x, Out o) { if (x.r.detected) g9(o, x.r.z[2]); }},
    {"z_theta", "rad", "measured theta", [](Row x, Out o) { if (x.r.detected) g9(o, x.r.z[3]); }},
    {"qp_status", "", "the QP's status (empty: no QP at this frame)",
     [](Row x, Out o) {
       if (x.r.control.qp_status != qp::Status::kNotRun) *o += qp::toString(x.r.control.qp_status);
     }},
    {"qp_iterations", "", "active-set iterations", [](Row x, Out o) { put(o, x.r.control.qp_iterations); }},
    {"qp_solve_us", "us", "QP solve time (0 with --no-timing)",
     [](Row x, Out o) { put(o, "%.3f", x.timing ? x.r.control.qp_solve_us : 0.0); }},
    {"softened", "", "1: the QP was solved with softened constraints",
     [](Row x, Out o) { put(o, x.r.control.softened); }},
  });
}

void estimatorColumns(std::vector<StepColumn>* c) {
  c->insert(c->end(), {
    {"kf_trace", "", "trace of the filter's covariance (0 without the filter)",
     [](Row x, Out o) { g9(o, x.r.kf_trace); }},
    {"nis", "", "normalised innovation squared of this frame's measurement (0: none)",
     [](Row x, Out o) { g9(o, x.r.nis); }},
    {"nu_xn", "", "innovation of x_n over its predicted std (empty: none)",
     [](Row x, Out o) { if (std::isfinite(x.r.innovation[0])) g9(o, x.r.innovation[0]); }},
    {"nu_yn", "", "the same, y_n", [](Row x, Out o) { if (std::isfinite(x.r.innovation[1])) g9(o, x.r.innovation[1]); }},
    {"nu_an", "", "the same, a_n", [](Row x, Out o) { if (std::isfinite(x.r.innovation[2])) g9(o, x.r.innovation[2]); }},
    {"nu_theta", "", "the same, theta",
     [](Row x, Out o) { if (std::isfinite(x.r.innovation[3])) g9(o, x.r.innovation[3]); }},
    {"kf_status", "", "what the filter did with the frame (empty without the filter)",
     [](Row x, Out o) { if (x.r.kf_trace > 0.0) *o += estimation::toString(x.r.kf_status); }},
    {"plane", "", "tag plane under the interaction matrix: tag | parallel (empty: none)",
     [](Row x, Out o) { *o += common::enumName(x.r.plane); }},
    {"phase", "", "mission phase: acquire | servo | traverse | done",
     [](Row x, Out o) { *o += common::enumName(x.r.phase); }},
    {"det_source", "", "where the detector found the tag: roi | full | none (empty: no image)",
     [](Row x, Out o) { if (x.det.ran) *o += common::enumName(x.det.source); }},
    {"det_us", "us", "detector time (0 with --no-timing)",
     [](Row x, Out o) { if (x.det.ran) put(o, "%.1f", x.timing ? x.det.detect_us : 0.0); }},
    {"tags_seen", "", "tags of the family the detector saw",
     [](Row x, Out o) { if (x.det.ran) put(o, x.det.tags_seen); }},
  });
}

void linkColumns(std::vector<StepColumn>* c) {
  c->insert(c->end(), {
    {"image_age_ms", "ms", "link: capture -> the pipeline started on the frame (empty: no link)",
     [](Row x, Out o) { if (x.link.valid) put(o, "%.3f", x.timing ? x.link.image_age_ms : 0.0); }},
    {"latency_ms", "ms", "link: capture -> its setpoint left the socket",
     [](Row x, Out o) { if (x.link.valid) put(o, "%.3f", x.timing ? x.link.latency_ms : 0.0); }},
    {"setpoint_sent", "", "link: 1 if a setpoint left (0 once the link has stopped)",
     [](Row x, Out o) { if (x.link.valid) put(o, x.link.sent); }},
    {"attitude", "", "link: 1 if ATTITUDE gave roll and pitch at the capture time",
     [](Row x, Out o) { if (x.link.valid) put(o, x.link.attitude); }},
  });
}

void truthColumns(std::vector<StepColumn>* c) {
  c->insert(c->end(), {
    {"true_x", "m", "simulation: body position north (world NED)",
     [](Row x, Out o) { if (x.truth.valid) f6(o, x.truth.x); }},
    {"true_y", "m", "east", [](Row x, Out o) { if (x.truth.valid) f6(o, x.truth.y); }},
    {"true_z", "m", "down", [](Row x, Out o) { if (x.truth.valid) f6(o, x.truth.z); }},
    {"true_yaw", "rad", "yaw", [](Row x, Out o) { if (x.truth.valid) f6(o, x.truth.yaw); }},
    {"true_roll", "rad", "roll", [](Row x, Out o) { if (x.truth.valid) f6(o, x.truth.roll); }},
    {"true_pitch", "rad", "pitch", [](Row x, Out o) { if (x.truth.valid) f6(o, x.truth.pitch); }},
    {"true_vx", "m/s", "velocity, yaw-frame forward",
     [](Row x, Out o) { if (x.truth.valid) f6(o, x.truth.v_body.x()); }},
    {"true_vy", "m/s", "velocity, right", [](Row x, Out o) { if (x.truth.valid) f6(o, x.truth.v_body.y()); }},
    {"true_vz", "m/s", "velocity, down", [](Row x, Out o) { if (x.truth.valid) f6(o, x.truth.v_body.z()); }},
    {"true_wz", "rad/s", "yaw rate", [](Row x, Out o) { if (x.truth.valid) f6(o, x.truth.yaw_rate); }},
    {"tag_in_fov", "", "1: the tag is wholly in the image",
     [](Row x, Out o) { if (x.truth.valid) put(o, x.truth.tag_in_fov); }},
    {"outlier", "", "1: the simulator displaced a corner of this detection",
     [](Row x, Out o) { if (x.truth.valid) put(o, x.truth.outlier); }},
    {"meas_nees", "", "(z - q_true)' R^-1 (z - q_true) of the measurement (empty: none)",
     [](Row x, Out o) {
       if (x.truth.valid && std::isfinite(x.truth.meas_nees)) put(o, "%.6g", x.truth.meas_nees);
     }},
    {"true_e_xn", "m", "true error (noise-free features of the true pose), x_n",
     [](Row x, Out o) { if (x.truth.valid && x.truth.e_valid) g9(o, x.truth.e[0]); }},
    {"true_e_yn", "m", "true error, y_n",
     [](Row x, Out o) { if (x.truth.valid && x.truth.e_valid) g9(o, x.truth.e[1]); }},
    {"true_e_an", "m", "true error, a_n",
     [](Row x, Out o) { if (x.truth.valid && x.truth.e_valid) g9(o, x.truth.e[2]); }},
    {"true_e_theta", "rad", "true error, theta",
     [](Row x, Out o) { if (x.truth.valid && x.truth.e_valid) g9(o, x.truth.e[3]); }},
    {"true_e_norm", "", "|true error|",
     [](Row x, Out o) { if (x.truth.valid && x.truth.e_valid) g9(o, x.truth.e.norm()); }},
    // The fault text is ours (no commas or quotes), but quote it for any CSV reader.
    {"fault", "", "what went wrong at the frame, quoted (empty: nothing)",
     [](Row x, Out o) {
       if (x.r.fault != pipeline::Fault::kNone) *o += std::string("\"") + common::enumName(x.r.fault) + "\"";
     }},
  });
}

std::vector<StepColumn> makeColumns() {
  std::vector<StepColumn> c;
  frameColumns(&c);
  commandColumns(&c);
  estimatorColumns(&c);
  linkColumns(&c);
  truthColumns(&c);
  return c;
}

}  // namespace

const std::vector<StepColumn>& stepColumns() {
  static const std::vector<StepColumn> columns = makeColumns();
  return columns;
}

std::string stepColumnsMarkdown() {
  std::ostringstream os;
  os << "| column | unit | meaning |\n|---|---|---|\n";
  for (const StepColumn& c : stepColumns())
    os << "| `" << c.name << "` | " << c.unit << " | " << c.meaning << " |\n";
  return os.str();
}

std::string StepsCsvWriter::header() {
  std::string h;
  for (const StepColumn& c : stepColumns()) {
    if (!h.empty()) h += ',';
    h += c.name;
  }
  return h + "\n";
}

StepsCsvWriter::StepsCsvWriter(const std::string& path, bool record_timing)
    : path_(path), timing_(record_timing) {
  f_ = std::fopen(path.c_str(), "w");
  if (!f_) throw std::runtime_error(path + ": cannot create (" + std::strerror(errno) + ")");
  std::fputs(header().c_str(), f_);
}

StepsCsvWriter::~StepsCsvWriter() {
  if (f_) std::fclose(f_);
}

void StepsCsvWriter::write(const pipeline::StepRecord& r, const TruthRow& truth,
                           const DetectionRow& det, const LinkRow& link) {
  const StepRow row{r, truth, det, link, timing_};
  line_.clear();
  bool first = true;
  for (const StepColumn& c : stepColumns()) {
    if (!first) line_ += ',';
    first = false;
    c.cell(row, &line_);
  }
  line_ += '\n';
  errno = 0;
  if (std::fputs(line_.c_str(), f_) == EOF && error_.empty())
    error_ = path_ + ": write failed (" + (errno ? std::strerror(errno) : "unknown error") + ")";
}

void StepsCsvWriter::close() {
  if (!f_) return;
  const bool bad = std::ferror(f_) != 0;
  const bool close_failed = std::fclose(f_) != 0;
  f_ = nullptr;
  if (bad || close_failed) throw std::runtime_error(path_ + ": write failed");
}

}  // namespace tcmpc::runner
