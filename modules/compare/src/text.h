// Text helpers shared by the compare writers and readers (not part of the module's API):
// CSV lines, number formats and the write-then-rename of an output file.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace tcmpc::compare::detail {

/// A file-system-safe form of a name: letters, digits and . _ + - kept, others '_'.
std::string slug(const std::string& s);

/// Round-trip text of v ("%.17g"); "" for NaN (an empty CSV field).
std::string exact(double v);

/// v with `decimals` digits after the point; "" for none or a non-finite value.
std::string fixed(const std::optional<double>& v, int decimals);

/// One CSV line (with its '\n'); fields with ',' or '"' are quoted.
std::string csvLine(const std::vector<std::string>& fields);

/// The fields of one CSV line as csvLine writes it.
std::vector<std::string> csvSplit(const std::string& line);

/// The whole file as bytes. @throws std::runtime_error when it cannot be read.
std::string readText(const std::filesystem::path& p);

/// Writes p.tmp and renames it to p, so a reader never sees half a file.
/// @throws std::runtime_error when it cannot be written.
void writeFile(const std::filesystem::path& p, const std::string& text);

}  // namespace tcmpc::compare::detail
