#include "core/json.h"

#include <cmath>
#include <cstdint>
#include <limits>

#include "core/file.h"

namespace sinew {

bool JsonToInt(const Json& j, int* out) {
  // get<int>() would wrap 4294967297 to 1: integers outside int are not integers here.
  if (j.is_number_unsigned()) {
    const uint64_t u = j.get<uint64_t>();
    if (u > uint64_t(std::numeric_limits<int>::max())) return false;
    *out = int(u);
    return true;
  }
  if (!j.is_number_integer()) return false;
  const int64_t v = j.get<int64_t>();
  if (v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max()) return false;
  *out = int(v);
  return true;
}

Json ReadJson(const std::string& path) {
  const std::string text = ReadFileToString(path);
  try {
    return Json::parse(text);
  } catch (const Json::parse_error& e) {
    // Translate the byte offset into a line number for the message.
    size_t line = 1;
    for (size_t i = 0; i < std::min<size_t>(e.byte, text.size()); ++i) line += text[i] == '\n';
    SINEW_THROW_INPUT() << path << ":" << line << ": invalid JSON (" << e.what() << ")";
  } catch (const Json::exception& e) {
    // Other parser failures, e.g. a number out of range (1e999).
    SINEW_THROW_INPUT() << path << ": invalid JSON (" << e.what() << ")";
  }
}

std::string JsonFormat(const Json& j) {
  if (j.is_object() && j.contains("format") && j["format"].is_string()) {
    return j["format"].get<std::string>();
  }
  return "";
}

void CheckJsonFormat(const Json& j, const std::string& format, int max_version,
                     const std::string& name) {
  if (!j.is_object()) SINEW_THROW_INPUT() << name << ": expected a JSON object at the top level";
  if (!j.contains("format") || !j["format"].is_string()) {
    SINEW_THROW_INPUT() << name << ": missing field 'format' (expected \"" << format << "\")";
  }
  const std::string got = j["format"].get<std::string>();
  if (got != format) {
    SINEW_THROW_INPUT() << name << ": field 'format' is \"" << got << "\", expected \"" << format
                        << "\"";
  }
  int version = 0;
  if (!j.contains("version") || !JsonToInt(j["version"], &version)) {
    SINEW_THROW_INPUT() << name << ": missing integer field 'version'";
  }
  if (version < 1 || version > max_version) {
    SINEW_THROW_INPUT() << name << ": " << format << " version " << version
                        << " is not supported (this sinew reads versions 1.." << max_version
                        << "; a newer sinew may read it)";
  }
}

Json ReadJsonFormat(const std::string& path, const std::string& format, int max_version) {
  Json j = ReadJson(path);
  CheckJsonFormat(j, format, max_version, path);
  return j;
}

void WriteJson(const std::string& path, const Json& j, int indent) {
  WriteFileAtomic(path, j.dump(indent) + "\n");
}

Json MakeJsonDocument(const std::string& format, int version) {
  Json j = Json::object();
  j["format"] = format;
  j["version"] = version;
  return j;
}

std::string JsonReader::Field(const std::string& key) const { return where_ + "." + key; }

void JsonReader::Fail(const std::string& field, const std::string& expected) const {
  SINEW_THROW_INPUT() << field << ": expected " << expected;
}

bool JsonReader::Has(const std::string& key) const {
  return j_->is_object() && j_->contains(key) && !(*j_)[key].is_null();
}

JsonReader JsonReader::At(const std::string& key) const {
  if (!j_->is_object()) Fail(where_, "an object");
  auto it = j_->find(key);
  if (it == j_->end()) SINEW_THROW_INPUT() << Field(key) << ": missing field";
  return JsonReader(*it, Field(key));
}

JsonReader JsonReader::At(size_t index) const {
  if (!j_->is_array()) Fail(where_, "an array");
  if (index >= j_->size()) Fail(where_ + "[" + std::to_string(index) + "]", "an element");
  return JsonReader((*j_)[index], where_ + "[" + std::to_string(index) + "]");
}

size_t JsonReader::Size() const {
  if (!j_->is_array()) Fail(where_, "an array");
  return j_->size();
}

double JsonReader::AsDouble() const {
  if (!j_->is_number()) Fail(where_, "a number");
  const double v = j_->get<double>();
  if (!std::isfinite(v)) Fail(where_, "a finite number");
  return v;
}

std::vector<double> JsonReader::AsDoubles(int expected_size) const {
  if (!j_->is_array()) Fail(where_, "an array of numbers");
  if (expected_size >= 0 && int(j_->size()) != expected_size) {
    Fail(where_, "an array of " + std::to_string(expected_size) + " numbers, got " +
                     std::to_string(j_->size()));
  }
  std::vector<double> v;
  v.reserve(j_->size());
  for (size_t i = 0; i < j_->size(); ++i) v.push_back(At(i).AsDouble());
  return v;
}

double JsonReader::Double(const std::string& key) const { return At(key).AsDouble(); }
double JsonReader::Double(const std::string& key, double fallback) const {
  return Has(key) ? Double(key) : fallback;
}

int JsonReader::Int(const std::string& key) const {
  const JsonReader r = At(key);
  int v = 0;
  if (!JsonToInt(r.json(), &v)) Fail(r.where(), "an integer");
  return v;
}
int JsonReader::Int(const std::string& key, int fallback) const {
  return Has(key) ? Int(key) : fallback;
}

bool JsonReader::Bool(const std::string& key, bool fallback) const {
  if (!Has(key)) return fallback;
  const JsonReader r = At(key);
  if (!r.json().is_boolean()) Fail(r.where(), "true or false");
  return r.json().get<bool>();
}

std::string JsonReader::String(const std::string& key) const {
  const JsonReader r = At(key);
  if (!r.json().is_string()) Fail(r.where(), "a string");
  return r.json().get<std::string>();
}
std::string JsonReader::String(const std::string& key, const std::string& fallback) const {
  return Has(key) ? String(key) : fallback;
}

std::vector<double> JsonReader::Doubles(const std::string& key, int expected_size) const {
  return At(key).AsDoubles(expected_size);
}

std::vector<int> JsonReader::Ints(const std::string& key, int expected_size) const {
  const JsonReader r = At(key);
  if (!r.json().is_array()) Fail(r.where(), "an array of integers");
  if (expected_size >= 0 && int(r.json().size()) != expected_size) {
    Fail(r.where(), "an array of " + std::to_string(expected_size) + " integers, got " +
                        std::to_string(r.json().size()));
  }
  std::vector<int> v;
  for (size_t i = 0; i < r.json().size(); ++i) {
    int x = 0;
    if (!JsonToInt(r.json()[i], &x)) Fail(r.where() + "[" + std::to_string(i) + "]", "an integer");
    v.push_back(x);
  }
  return v;
}

std::vector<std::string> JsonReader::Strings(const std::string& key) const {
  const JsonReader r = At(key);
  if (!r.json().is_array()) Fail(r.where(), "an array of strings");
  std::vector<std::string> v;
  for (size_t i = 0; i < r.json().size(); ++i) {
    if (!r.json()[i].is_string()) Fail(r.where() + "[" + std::to_string(i) + "]", "a string");
    v.push_back(r.json()[i].get<std::string>());
  }
  return v;
}

Eigen::Vector3d JsonReader::Vector3(const std::string& key) const {
  const std::vector<double> v = Doubles(key, 3);
  return Eigen::Vector3d(v[0], v[1], v[2]);
}

std::vector<double> ToStdVector(const Eigen::VectorXd& v) {
  return std::vector<double>(v.data(), v.data() + v.size());
}

Json ToJson(const Eigen::Vector3d& v) { return Json::array({v.x(), v.y(), v.z()}); }

Json MeasuredOrNull(double value) { return value >= 0 ? Json(value) : Json(nullptr); }

}  // namespace sinew
