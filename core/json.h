#pragma once
// JSON files with a "format" name and a "version" integer, and checked field access whose errors
// name the file and the field.

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/error.h"

namespace sinew {

using Json = nlohmann::json;

// Parses a JSON file; throws InputError naming `path` and the line on a syntax error.
Json ReadJson(const std::string& path);
// Reads a JSON file and checks `"format" == format` and `1 <= "version" <= max_version`.
Json ReadJsonFormat(const std::string& path, const std::string& format, int max_version);
// Same check on an already-parsed document; `name` is used in messages.
void CheckJsonFormat(const Json& j, const std::string& format, int max_version,
                     const std::string& name);
// Returns the "format" field of a parsed document ("" if absent).
std::string JsonFormat(const Json& j);
// Writes pretty-printed (indent 1 keeps big arrays short) atomically.
void WriteJson(const std::string& path, const Json& j, int indent = 1);
// A document skeleton {"format": format, "version": version}.
Json MakeJsonDocument(const std::string& format, int version);
// Stores an integer number that fits an int in *out; false for other values (2^32 + 1, 1.5,
// "3"), which nlohmann's get<int>() would wrap or truncate.
bool JsonToInt(const Json& j, int* out);

// A view on a JSON object that remembers where it came from ("actor.json: muscles[3].points"),
// so every error names the file and the field.
class JsonReader {
 public:
  JsonReader(const Json& j, std::string where) : j_(&j), where_(std::move(where)) {}

  const Json& json() const { return *j_; }
  const std::string& where() const { return where_; }
  bool Has(const std::string& key) const;
  JsonReader At(const std::string& key) const;  // throws if missing
  JsonReader At(size_t index) const;            // throws if not an array or out of range
  size_t Size() const;                          // array size; throws if not an array

  double Double(const std::string& key) const;
  double Double(const std::string& key, double fallback) const;
  int Int(const std::string& key) const;
  int Int(const std::string& key, int fallback) const;
  bool Bool(const std::string& key, bool fallback) const;
  std::string String(const std::string& key) const;
  std::string String(const std::string& key, const std::string& fallback) const;
  // Arrays of numbers, checked for length (expected < 0: any) and finiteness.
  std::vector<double> Doubles(const std::string& key, int expected_size = -1) const;
  std::vector<int> Ints(const std::string& key, int expected_size = -1) const;
  std::vector<std::string> Strings(const std::string& key) const;
  Eigen::Vector3d Vector3(const std::string& key) const;
  // This node itself as a number / number array.
  double AsDouble() const;
  std::vector<double> AsDoubles(int expected_size = -1) const;

  [[noreturn]] void Fail(const std::string& field, const std::string& expected) const;

 private:
  std::string Field(const std::string& key) const;
  const Json* j_;
  std::string where_;
};

std::vector<double> ToStdVector(const Eigen::VectorXd& v);
Json ToJson(const Eigen::Vector3d& v);
// A measurement that may be missing, held as summaries hold it (negative = none): the number, or
// null. Reports carry null, never a sentinel number, for a missing value.
Json MeasuredOrNull(double value);

}  // namespace sinew
