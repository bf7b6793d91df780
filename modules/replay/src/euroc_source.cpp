// EuRoC / ASL: data.csv ("#timestamp [ns],filename", one row per image) and sensor.yaml
// (Kalibr's camera description: camera_model pinhole, intrinsics [fu, fv, cu, cv],
// resolution [w, h], distortion_model radial-tangential or equidistant with
// distortion_coefficients, T_BS the sensor's pose on the body).
#include "euroc_source.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <charconv>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "file_list.h"
#include "tcmpc/common/enum_names.h"

namespace tcmpc::replay {
namespace {
namespace fs = std::filesystem;

/// The camera folder: `path` itself, path/<cam>, or path/mav0/<cam>.
fs::path cameraFolder(const fs::path& path, const std::string& cam) {
  if (fs::exists(path / "data.csv")) return path;
  if (fs::exists(path / cam / "data.csv")) return path / cam;
  return path / "mav0" / cam;
}

/// One data.csv row: its stamp (ns) and file name; "" or what is wrong with it.
std::string parseRow(const std::string& line, std::int64_t* ns, std::string* file) {
  const auto comma = line.find(',');
  if (comma == std::string::npos) return "no ',' between the stamp and the file name";
  const char* b = line.data();
  const auto r = std::from_chars(b, b + comma, *ns);
  if (r.ec != std::errc() || r.ptr != b + comma) return "the stamp is not an integer (ns)";
  *file = line.substr(comma + 1);
  while (!file->empty() && (file->back() == '\r' || file->back() == ' ')) file->pop_back();
  while (!file->empty() && file->front() == ' ') file->erase(0, 1);
  if (file->empty()) return "no file name";
  return "";
}

struct Rows {
  std::vector<fs::path> files;
  std::vector<double> t;  // s from the first
  std::string cut;        // a last row cut short ("" = none)
};

Rows readCsv(const fs::path& dir) {
  const fs::path csv = dir / "data.csv";
  std::ifstream in(csv, std::ios::binary);
  if (!in) throw InputError(csv.string() + ": cannot open");
  std::string text((std::istreambuf_iterator<char>(in)), {});
  const bool ends_clean = !text.empty() && text.back() == '\n';
  std::istringstream lines(text);
  Rows rows;
  std::string line;
  std::int64_t first = 0, last = 0;
  int no = 0;
  while (std::getline(lines, line)) {
    ++no;
    if (line.empty() || line[0] == '#' || line.find_first_not_of(" \r") == std::string::npos)
      continue;
    std::int64_t ns = 0;
    std::string file;
    const std::string err = parseRow(line, &ns, &file);
    const std::string where = csv.string() + ":" + std::to_string(no) + ": ";
    const bool last_line = lines.peek() == EOF && !ends_clean;
    const bool missing = err.empty() && !fs::exists(dir / "data" / file);
    if (last_line && (!err.empty() || missing)) {  // the file ends inside this row
      rows.cut = where + "the last row is cut short ('" + line + "'): not replayed";
      break;
    }
    if (!err.empty()) throw InputError(where + err + ": '" + line + "'");
    if (rows.files.empty()) first = ns;
    else if (ns <= last)
      throw InputError(where + "stamps must increase (" + std::to_string(ns) + " after " +
                       std::to_string(last) + ")");
    last = ns;
    rows.files.push_back(dir / "data" / file);
    rows.t.push_back(static_cast<double>(ns - first) * 1e-9);
  }
  if (rows.files.empty()) throw InputError(csv.string() + ": no image rows");
  return rows;
}

std::vector<double> numbers(const YAML::Node& n, const std::string& where, const char* key,
                            size_t count) {
  std::vector<double> v;
  try {
    for (const auto& x : n[key]) v.push_back(x.as<double>());
  } catch (const YAML::Exception&) {
    throw InputError(where + ": " + key + " must be a list of numbers");
  }
  if (count > 0 && v.size() != count)
    throw InputError(where + ": " + key + " has " + std::to_string(v.size()) + " numbers, not " +
                     std::to_string(count));
  return v;
}

/// sensor.yaml as intrinsics with their distortion; T_BS is checked (16 numbers) and
/// reported, not applied (the mount is camera.mount).
features::CameraIntrinsics readSensor(const fs::path& file, std::string* note) {
  std::ifstream in(file);
  if (!in) throw InputError(file.string() + ": cannot open (the camera's calibration)");
  std::string text((std::istreambuf_iterator<char>(in)), {});
  if (text.rfind("%YAML", 0) == 0) text.erase(0, text.find('\n'));  // OpenCV's directive
  YAML::Node y;
  try {
    y = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw InputError(file.string() + ": not YAML (" + e.what() + ")");
  }
  const std::string where = file.string();
  const std::string model = y["camera_model"] ? y["camera_model"].as<std::string>() : "pinhole";
  if (model != "pinhole")
    throw InputError(where + ": camera_model '" + model + "' is not read (pinhole)");
  const auto k = numbers(y, where, "intrinsics", 4);
  const auto res = numbers(y, where, "resolution", 2);
  features::CameraIntrinsics c;
  c.px = k[0], c.py = k[1], c.u0 = k[2], c.v0 = k[3];
  c.width = static_cast<int>(res[0]);
  c.height = static_cast<int>(res[1]);
  const std::string dm =
      y["distortion_model"] ? y["distortion_model"].as<std::string>() : "radial-tangential";
  const auto d = y["distortion_coefficients"] ? numbers(y, where, "distortion_coefficients", 0)
                                              : std::vector<double>(4, 0.0);
  if (dm == "radial-tangential" || dm == "radtan" || dm == "plumb_bob") {
    if (d.size() < 4 || d.size() > 5)
      throw InputError(where + ": radial-tangential takes 4 or 5 distortion_coefficients");
    c.distortion = features::LensModel::kPlumbBob;
    c.k1 = d[0], c.k2 = d[1], c.p1 = d[2], c.p2 = d[3], c.k3 = d.size() > 4 ? d[4] : 0.0;
  } else if (dm == "equidistant") {
    if (d.size() != 4) throw InputError(where + ": equidistant takes 4 distortion_coefficients");
    c.distortion = features::LensModel::kEquidistant;
    c.k1 = d[0], c.k2 = d[1], c.k3 = d[2], c.k4 = d[3];
  } else {
    throw InputError(where + ": distortion_model '" + dm +
                     "' is not applied (radial-tangential, equidistant)");
  }
  if (std::all_of(d.begin(), d.end(), [](double v) { return v == 0.0; }))
    c.distortion = features::LensModel::kNone;
  *note = y["T_BS"] ? "T_BS read" : "no T_BS";
  if (y["T_BS"]) numbers(y["T_BS"], where + ": T_BS", "data", 16);
  return c;
}

}  // namespace

bool isEuroc(const std::string& path) {
  const fs::path p(path);
  if (!fs::is_directory(p)) return false;
  return fs::is_directory(p / "mav0") ||
         (fs::exists(p / "data.csv") && fs::is_directory(p / "data")) ||
         fs::exists(p / "cam0" / "data.csv");
}

std::unique_ptr<FrameSource> openEuroc(const std::string& path, const SourceOptions& options) {
  const std::string cam = options.sensor_label.empty() ? "cam0" : options.sensor_label;
  const fs::path dir = cameraFolder(path, cam);
  if (!fs::exists(dir / "data.csv"))
    throw InputError(path + ": EuRoC layout without " + (dir / "data.csv").string() +
                     " (--sensor-label names the camera folder, default cam0)");
  Rows rows = readCsv(dir);
  std::string note;
  std::optional<features::CameraIntrinsics> k;
  if (fs::exists(dir / "sensor.yaml")) k = readSensor(dir / "sensor.yaml", &note);
  const std::string d = "EuRoC " + dir.string() + " (" + std::to_string(rows.files.size()) +
                        " images, data.csv" +
                        (k ? std::string(", sensor.yaml ") + common::enumName(k->distortion) + ", " + note
                           : std::string()) +
                        ")";
  return openFileList(std::move(rows.files), std::move(rows.t), d, k, rows.cut);
}

}  // namespace tcmpc::replay
