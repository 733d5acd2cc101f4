#pragma once
// Solved animation curves (DESIGN §4 "Solve"): one value per frame and channel, written as
// `curves.json` (`sinew.curves` v1), `curves.csv` and Maya `.anim` (animImportExport ASCII).
//
// Channel names are "<group>/<name>": `strain/<muscle>`, `jaw/<control>`, `eye_left/yaw`,
// `eye_left/pitch`, `eye_right/yaw`, `eye_right/pitch`. Values are in sinew's units: strains
// and jaw controls unitless, angles in radians (degrees only in `.anim` with angularUnit deg).

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/json.h"

namespace sinew {

struct Curves {
  double fps = 60;      // Frames per second, > 0.
  int first_frame = 0;  // Frame number of row 0.
  std::vector<std::string> channels;
  Eigen::MatrixXd values;  // frames × channels.
  Json provenance = Json::object();  // sinew version, puppet hash, options, … (JSON only).

  int num_frames() const { return static_cast<int>(values.rows()); }
  int num_channels() const { return static_cast<int>(channels.size()); }
  int last_frame() const { return first_frame + num_frames() - 1; }
  // Column of `channel`, or -1.
  int ChannelIndex(const std::string& channel) const;
  // Throws InputError: fps not finite > 0, empty/duplicate/badly formed channel names, values not
  // frames × channels or not finite, provenance not an object.
  void Check() const;
};

// Channel names.
std::string StrainChannel(const std::string& muscle);  // "strain/<muscle>"
std::string JawChannel(const std::string& control);    // "jaw/<control>"
// side "left" | "right", angle "yaw" | "pitch": "eye_left/yaw".
std::string EyeChannel(const std::string& side, const std::string& angle);

// What a channel's values measure, for formats that carry units (.anim "output").
enum class ChannelUnit { kUnitless, kAngle };
const char* ToString(ChannelUnit unit);
// Angles: channels of an `eye_*` group and leaves named yaw, pitch or roll. Everything else
// (strains, jaw controls) is unitless.
ChannelUnit ChannelUnitOf(const std::string& channel);

// curves.json: {"format": "sinew.curves", "version": 1, "fps", "first_frame", "frame_count",
// "channels": [...], "values": [[row of frame 0], ...], "provenance": {...}}. Doubles round-trip
// exactly.
void WriteCurvesJson(const std::string& path, const Curves& curves);
Curves ReadCurvesJson(const std::string& path);

// curves.csv: header `frame,<channel>,...`, then one row per frame with the frame number and
// values (the fewest of 15-17 significant digits that read back exactly, so a round trip is
// exact). CSV carries no frame rate: the reader takes it. Frames must be consecutive integers.
void WriteCurvesCsv(const std::string& path, const Curves& curves);
Curves ReadCurvesCsv(const std::string& path, double fps);

enum class AngularUnit { kDegrees, kRadians };
const char* ToString(AngularUnit unit);  // "deg", "rad" (the .anim keywords)

struct AnimExportOptions {
  // Maya node that carries one keyable attribute per channel.
  std::string node = "sinew_face";
  // Unit of angular curves (the header's angularUnit); Maya's UI default is degrees.
  AngularUnit angular_unit = AngularUnit::kDegrees;
  // Written to the header's mayaVersion line; the importer does not depend on it.
  std::string maya_version = "2024";

  void Check() const;  // Throws InputError naming the bad field.
};

// Maya attribute for a channel: every character outside [A-Za-z0-9_] becomes '_'
// ("strain/zygomaticus_major_L" -> "strain_zygomaticus_major_L"); a leading digit gets a '_'.
std::string AnimAttributeName(const std::string& channel);
// Maya's timeUnit keyword for a frame rate: game 15, film 24, pal 25, ntsc 30, show 48, palf 50,
// ntscf 60, and "<n>fps" for Maya's other integer rates (e.g. 120fps) and 23.976fps, 29.97fps,
// 47.952fps, 59.94fps. Throws InputError for a rate Maya cannot represent.
std::string MayaTimeUnit(double fps);
// Inverse of MayaTimeUnit; throws InputError on an unknown keyword.
double FpsFromMayaTimeUnit(const std::string& time_unit);

// Maya animImportExport ASCII (.anim v1.1): header lines, then per channel
//   anim <attr> <attr> <node> 0 0 <index>;
//   animData { input time; output unitless|angular; weighted 0; preInfinity constant;
//              postInfinity constant; keys { <frame> <value> linear linear 1 1 0; … } }
// with a key at every frame. Throws InputError if two channels map to the same attribute.
void WriteCurvesAnim(const std::string& path, const Curves& curves,
                     const AnimExportOptions& options = AnimExportOptions());
// Reads a .anim with one time-input curve per attribute, keyed at the same consecutive integer
// frames (as WriteCurvesAnim writes; other layouts raise InputError). Channels are the attribute
// names, or, when `channels` is given, the channels whose AnimAttributeName matches (every one
// must be present). Angular curves come back in radians.
Curves ReadCurvesAnim(const std::string& path, const std::vector<std::string>& channels = {});

}  // namespace sinew
