#include "tcmpc/runner/records.h"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "tcmpc/pipeline/mission.h"

namespace tcmpc::runner {

const char* StepsCsvWriter::header() {
  return "t,frame,detected,predicted,servoing,hover,"
         "q_xn,q_yn,q_an,q_theta,e_xn,e_yn,e_an,e_theta,e_norm,"
         "u_vx,u_vy,u_vz,u_wz,u_raw_vx,u_raw_vy,u_raw_vz,u_raw_wz,limited,"
         "z_xn,z_yn,z_an,z_theta,"
         "qp_status,qp_iterations,qp_solve_us,softened,kf_trace,nis,kf_status,plane,"
         "phase,det_source,det_us,tags_seen,image_age_ms,latency_ms,setpoint_sent,attitude,"
         "true_x,true_y,true_z,true_yaw,true_roll,true_pitch,true_vx,true_vy,true_vz,true_wz,"
         "tag_in_fov,outlier,meas_nees,"
         "true_e_xn,true_e_yn,true_e_an,true_e_theta,true_e_norm,fault\n";
}

StepsCsvWriter::StepsCsvWriter(const std::string& path, bool record_timing)
    : path_(path), timing_(record_timing) {
  f_ = std::fopen(path.c_str(), "w");
  if (!f_) throw std::runtime_error(path + ": cannot create (" + std::strerror(errno) + ")");
  std::fputs(header(), f_);
}

StepsCsvWriter::~StepsCsvWriter() {
  if (f_) std::fclose(f_);
}

void StepsCsvWriter::write(const pipeline::StepRecord& r, const TruthRow& truth,
                           const DetectionRow& det, const LinkRow& link) {
  const auto& q = r.q;
  const auto& e = r.e;
  std::fprintf(f_, "%.6f,%d,%d,%d,%d,%d,", r.t, r.frame, r.detected, r.predicted, r.servoing,
               r.hover);
  std::fprintf(f_, "%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,", q[0], q[1], q[2], q[3], e[0],
               e[1], e[2], e[3], r.e_norm);
  // The command as sent, exactly (17 digits): a MAVLink setpoint is its float32, which 9
  // digits do not always decide.
  std::fprintf(f_, "%.17g,%.17g,%.17g,%.17g,%.9g,%.9g,%.9g,%.9g,%d,", r.u[0], r.u[1], r.u[2],
               r.u[3], r.u_raw[0], r.u_raw[1], r.u_raw[2], r.u_raw[3], r.limited);
  if (r.detected) {
    std::fprintf(f_, "%.9g,%.9g,%.9g,%.9g,", r.z[0], r.z[1], r.z[2], r.z[3]);
  } else {
    std::fputs(",,,,", f_);
  }
  // An empty qp_status: no QP was solved at this frame.
  const char* qp_status =
      r.control.qp_status == qp::Status::kNotRun ? "" : qp::toString(r.control.qp_status);
  std::fprintf(f_, "%s,%d,%.3f,%d,%.9g,%.9g,", qp_status, r.control.qp_iterations,
               timing_ ? r.control.qp_solve_us : 0.0, r.control.softened, r.kf_trace, r.nis);
  // What the estimator did with this frame (empty without one).
  std::fprintf(f_, "%s,", r.kf_trace > 0.0 ? estimation::toString(r.kf_status) : "");
  std::fprintf(f_, "%s,", common::enumName(r.plane));  // tag | parallel | empty: no L_u
  if (det.ran) {
    std::fprintf(f_, "%s,%s,%.1f,%d,", common::enumName(r.phase), common::enumName(det.source),
                 timing_ ? det.detect_us : 0.0, det.tags_seen);
  } else {
    std::fprintf(f_, "%s,,,,", common::enumName(r.phase));
  }
  if (link.valid) {
    std::fprintf(f_, "%.3f,%.3f,%d,%d,", timing_ ? link.image_age_ms : 0.0,
                 timing_ ? link.latency_ms : 0.0, link.sent, link.attitude);
  } else {
    std::fputs(",,,,", f_);
  }
  if (truth.valid) {
    std::fprintf(f_, "%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%d,%d,", truth.x, truth.y,
                 truth.z, truth.yaw, truth.roll, truth.pitch, truth.v_body.x(), truth.v_body.y(),
                 truth.v_body.z(), truth.yaw_rate, truth.tag_in_fov, truth.outlier);
    if (std::isfinite(truth.meas_nees)) {
      std::fprintf(f_, "%.6g,", truth.meas_nees);
    } else {
      std::fputs(",", f_);
    }
  } else {
    std::fputs(",,,,,,,,,,,,,", f_);
  }
  if (truth.valid && truth.e_valid) {
    const auto& t = truth.e;
    std::fprintf(f_, "%.9g,%.9g,%.9g,%.9g,%.9g,", t[0], t[1], t[2], t[3], t.norm());
  } else {
    std::fputs(",,,,,", f_);
  }
  // The fault text is ours (no commas or quotes), but quote it for any CSV reader.
  if (r.fault == pipeline::Fault::kNone) {
    std::fputs("\n", f_);
  } else {
    std::fprintf(f_, "\"%s\"\n", common::enumName(r.fault));
  }
}

void StepsCsvWriter::close() {
  if (!f_) return;
  const bool bad = std::ferror(f_) != 0;
  const bool close_failed = std::fclose(f_) != 0;
  f_ = nullptr;
  if (bad || close_failed) throw std::runtime_error(path_ + ": write failed");
}

}  // namespace tcmpc::runner
