#include "synth/performance.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "core/error.h"
#include "core/random.h"

namespace sinew::synth {
namespace {

double Smooth(double t) {
  t = std::clamp(t, 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

// Piecewise-smooth channel through keyframes (smoothstep between keys).
class Channel {
 public:
  void Key(double frame, double value) { keys_.emplace_back(frame, value); }
  double At(double f) const {
    if (keys_.empty()) return 0.0;
    if (f <= keys_.front().first) return keys_.front().second;
    for (size_t k = 1; k < keys_.size(); ++k) {
      if (f <= keys_[k].first) {
        const auto& a = keys_[k - 1];
        const auto& b = keys_[k];
        const double t = (f - a.first) / std::max(1e-9, b.first - a.first);
        return a.second + (b.second - a.second) * Smooth(t);
      }
    }
    return keys_.back().second;
  }

 private:
  std::vector<std::pair<double, double>> keys_;
};

// Attack-hold-release envelope over [start, end).
double Envelope(double f, double start, double end, double attack_frac = 0.25, double release_frac = 0.25) {
  const double len = end - start;
  if (f <= start || f >= end || len <= 0) return 0.0;
  const double t = (f - start) / len;
  if (t < attack_frac) return Smooth(t / attack_frac);
  if (t > 1.0 - release_frac) return Smooth((1.0 - t) / release_frac);
  return 1.0;
}

// Actuator groups: base names with their _L/_R members (or the centre actuator).
std::vector<std::vector<int>> Groups(const SynthFace& face) {
  std::map<std::string, std::vector<int>> by_base;
  std::vector<std::string> order;
  for (int k = 0; k < face.num_actuators(); ++k) {
    std::string base = face.actuators()[k].name;
    if (face.actuators()[k].side != MuscleSide::kCenter) base = base.substr(0, base.size() - 2);
    if (!by_base.count(base)) order.push_back(base);
    by_base[base].push_back(k);
  }
  std::vector<std::vector<int>> groups;
  for (const auto& b : order) groups.push_back(by_base[b]);
  return groups;
}

void SetGroup(const SynthFace& face, const std::string& base, double value, double asym, FaceState* s) {
  for (int k = 0; k < face.num_actuators(); ++k) {
    const Actuator& a = face.actuators()[k];
    std::string b = a.name;
    if (a.side != MuscleSide::kCenter) b = b.substr(0, b.size() - 2);
    if (b != base) continue;
    const double side_gain = a.side == MuscleSide::kLeft ? 1.0 + asym : a.side == MuscleSide::kRight ? 1.0 - asym : 1.0;
    s->activation[k] = std::clamp(s->activation[k] + value * side_gain, 0.0, 1.0);
  }
}

struct Emotion {
  const char* name;
  std::vector<std::pair<const char*, double>> groups;
  double jaw_open;
};

const std::vector<Emotion>& Emotions() {
  static const std::vector<Emotion> kEmotions = {
      {"happy", {{"zygomaticus_major", 0.9}, {"orbicularis_oculi_orbital", 0.5}, {"zygomaticus_minor", 0.3}, {"levator_labii_superioris", 0.25}}, 0.12},
      {"sad", {{"depressor_anguli_oris", 0.7}, {"frontalis_medial", 0.6}, {"corrugator_supercilii", 0.5}, {"mentalis", 0.4}}, 0.0},
      {"surprise", {{"frontalis_medial", 0.9}, {"frontalis_lateral", 0.9}, {"levator_palpebrae", 0.8}}, 0.45},
      {"anger", {{"corrugator_supercilii", 0.9}, {"procerus", 0.7}, {"depressor_supercilii", 0.6}, {"orbicularis_oris_upper", 0.5}, {"orbicularis_oris_lower", 0.5}, {"levator_labii_alaeque_nasi", 0.4}}, 0.0},
      {"disgust", {{"levator_labii_alaeque_nasi", 0.9}, {"levator_labii_superioris", 0.6}, {"procerus", 0.4}, {"depressor_labii_inferioris", 0.3}, {"orbicularis_oculi_orbital", 0.3}}, 0.05},
      {"fear", {{"frontalis_medial", 0.7}, {"corrugator_supercilii", 0.5}, {"risorius", 0.7}, {"levator_palpebrae", 0.6}, {"platysma", 0.5}}, 0.2},
      {"pucker", {{"orbicularis_oris_upper", 0.9}, {"orbicularis_oris_lower", 0.9}, {"buccinator", 0.3}}, 0.0},
      {"smile_open", {{"zygomaticus_major", 0.8}, {"risorius", 0.3}, {"orbicularis_oculi_orbital", 0.4}, {"depressor_labii_inferioris", 0.3}}, 0.35},
  };
  return kEmotions;
}

// Visemes for speech: lip groups and jaw opening.
const std::vector<Emotion>& Visemes() {
  static const std::vector<Emotion> kVisemes = {
      {"rest", {}, 0.05},
      {"aa", {{"depressor_labii_inferioris", 0.2}}, 0.5},
      {"oo", {{"orbicularis_oris_upper", 0.7}, {"orbicularis_oris_lower", 0.7}, {"buccinator", 0.2}}, 0.15},
      {"ee", {{"risorius", 0.5}, {"zygomaticus_major", 0.2}, {"buccinator", 0.3}}, 0.2},
      {"mbp", {{"orbicularis_oris_upper", 0.45}, {"orbicularis_oris_lower", 0.45}, {"mentalis", 0.3}}, -0.02},
      {"fv", {{"depressor_labii_inferioris", 0.5}, {"levator_labii_superioris", 0.25}}, 0.1},
      {"oh", {{"orbicularis_oris_upper", 0.4}, {"orbicularis_oris_lower", 0.4}}, 0.35},
      {"th", {{"depressor_labii_inferioris", 0.2}, {"levator_labii_superioris", 0.1}}, 0.18},
  };
  return kVisemes;
}

// Gaze: fixations with fast saccades (about 3 frames) and small vergence; blinks.
void AddEyes(const SynthFace& face, std::vector<FaceState>* states, Random* rng, double range = 1.0) {
  const int n = int(states->size());
  const int lid = face.ActuatorIndex("orbicularis_oculi_palpebral_L");
  const int lid_r = face.ActuatorIndex("orbicularis_oculi_palpebral_R");
  double yaw = rng->Uniform(-0.15, 0.15), pitch = rng->Uniform(-0.1, 0.1);
  double next_saccade = rng->Uniform(10, 50), next_blink = rng->Uniform(30, 200);
  double prev_yaw = yaw, prev_pitch = pitch, saccade_start = -100;
  for (int f = 0; f < n; ++f) {
    if (f >= next_saccade) {
      prev_yaw = yaw;
      prev_pitch = pitch;
      yaw = std::clamp(rng->Normal(0, 0.22 * range), -0.5, 0.5);
      pitch = std::clamp(rng->Normal(0, 0.15 * range), -0.35, 0.3);
      saccade_start = f;
      next_saccade = f + rng->Uniform(15, 70);
    }
    const double t = Smooth((f - saccade_start) / 3.0);
    const double y = prev_yaw + (yaw - prev_yaw) * t, p = prev_pitch + (pitch - prev_pitch) * t;
    FaceState& s = (*states)[f];
    s.eye_left = Eigen::Vector2d(y - 0.02, p);
    s.eye_right = Eigen::Vector2d(y + 0.02, p);
    if (f >= next_blink && lid >= 0) {
      const double b = Envelope(f, next_blink, next_blink + 10, 0.4, 0.6);
      s.activation[lid] = std::max(s.activation[lid], 0.9 * b);
      s.activation[lid_r] = std::max(s.activation[lid_r], 0.9 * b);
      if (f >= next_blink + 10) next_blink = f + rng->Uniform(90, 260);
    }
  }
}

void ApplyCombination(const SynthFace& face, const Emotion& e, double weight, double asym, FaceState* s) {
  for (const auto& [group, value] : e.groups) SetGroup(face, group, value * weight, asym, s);
  s->jaw[0] += e.jaw_open * weight;
}

}  // namespace

std::vector<ClipSpec> PlanClips(int total_frames) {
  if (total_frames < 48) SINEW_THROW_INPUT() << "--frames: expected at least 48, got " << total_frames;
  const int clips = std::clamp(total_frames / 24, 2, 80);
  std::vector<ClipSpec> specs;
  const int per = total_frames / clips;
  int facs = 0, emotion = 0, speech = 0, rom = 0;
  for (int c = 0; c < clips; ++c) {
    ClipSpec s;
    s.frames = per + (c < total_frames % clips ? 1 : 0);
    if (c < 2) {
      s.kind = "rom";
      s.variant = rom++;
    } else if ((c - 2) % 2 == 0) {
      s.kind = "speech";
      s.variant = speech++;
    } else if (((c - 2) / 2) % 2 == 0) {
      s.kind = "facs";
      s.variant = facs++;
    } else {
      s.kind = "emotion";
      s.variant = emotion++;
    }
    char name[64];
    std::snprintf(name, sizeof(name), "%03d_%s_%02d", c, s.kind.c_str(), s.variant);
    s.name = name;
    specs.push_back(s);
  }
  return specs;
}

std::vector<FaceState> GenerateClip(const SynthFace& face, const ClipSpec& spec, uint64_t seed) {
  Random rng = Random(seed).Fork(std::hash<std::string>{}(spec.name) & 0xffffffff);
  const int n = spec.frames;
  std::vector<FaceState> states(n, face.NeutralState());
  const auto groups = Groups(face);
  if (spec.kind == "rom") {
    // Jaw range of motion (open, lateral, protrusion, combinations) and gaze sweeps.
    Channel open, lateral, protrusion, yaw, pitch;
    // Sweeps of at least ~20 frames (a third of a second) each.
    const int phases = std::clamp(n / 20, 2, 6);
    for (int k = 0; k <= phases; ++k) {
      const double f = double(k) * (n - 1) / phases;
      const int which = (k + spec.variant) % 3;
      open.Key(f, k % 2 == 1 ? (which == 0 ? 1.0 : 0.5) : 0.0);
      lateral.Key(f, k % 2 == 1 && which == 1 ? (k % 4 == 1 ? 1.0 : -1.0) : 0.0);
      protrusion.Key(f, k % 2 == 1 && which == 2 ? 1.0 : (k % 2 == 1 ? 0.0 : -0.1 * (k % 3 == 0)));
      yaw.Key(f, spec.variant == 1 ? 0.5 * std::sin(k * 1.3) : 0.0);
      pitch.Key(f, spec.variant == 1 ? 0.3 * std::cos(k * 1.7) : 0.0);
    }
    for (int f = 0; f < n; ++f) {
      states[f].jaw = face.ClampJaw(Eigen::Vector3d(open.At(f), lateral.At(f), protrusion.At(f)));
      states[f].eye_left = states[f].eye_right = Eigen::Vector2d(yaw.At(f), pitch.At(f));
    }
    if (spec.variant != 1) AddEyes(face, &states, &rng, 0.5);
    return states;
  }
  if (spec.kind == "facs") {
    // One action (bilateral group), sometimes two in succession; peak 0.6-1.0.
    const std::vector<int>& g = groups[spec.variant % groups.size()];
    const std::vector<int>& g2 = groups[(spec.variant * 7 + 3) % groups.size()];
    const double peak = rng.Uniform(0.6, 1.0), peak2 = rng.Uniform(0.4, 0.9);
    const double asym = rng.Uniform(-0.08, 0.08);
    const bool two = n >= 60 && rng.Bernoulli(0.4);
    for (int f = 0; f < n; ++f) {
      const double e1 = Envelope(f, 0, two ? 0.55 * n : n);
      const double e2 = two ? Envelope(f, 0.45 * n, n) : 0.0;
      for (int k : g) {
        const double side = face.actuators()[k].side == MuscleSide::kLeft ? 1 + asym : face.actuators()[k].side == MuscleSide::kRight ? 1 - asym : 1;
        states[f].activation[k] = std::clamp(peak * e1 * side, 0.0, 1.0);
      }
      for (int k : g2) states[f].activation[k] = std::max(states[f].activation[k], peak2 * e2);
    }
    AddEyes(face, &states, &rng, 0.6);
    return states;
  }
  if (spec.kind == "emotion") {
    const auto& emotions = Emotions();
    const Emotion& a = emotions[spec.variant % emotions.size()];
    const Emotion& b = emotions[(spec.variant + 3) % emotions.size()];
    const double wa = rng.Uniform(0.6, 1.0), wb = rng.Uniform(0.4, 0.9), asym = rng.Uniform(-0.1, 0.1);
    for (int f = 0; f < n; ++f) {
      FaceState& s = states[f];
      ApplyCombination(face, a, wa * Envelope(f, 0, 0.65 * n, 0.3, 0.3), asym, &s);
      ApplyCombination(face, b, wb * Envelope(f, 0.4 * n, n, 0.3, 0.3), -asym, &s);
      s.jaw = face.ClampJaw(s.jaw);
    }
    AddEyes(face, &states, &rng, 1.0);
    return states;
  }
  if (spec.kind == "speech") {
    // Syllables at 4-6 Hz: a viseme target every ~10-15 frames, smoothly interpolated.
    const auto& visemes = Visemes();
    std::vector<std::pair<double, int>> keys;
    double f = 0;
    while (f < n + 15) {
      keys.emplace_back(f, rng.UniformInt(int(visemes.size())));
      f += rng.Uniform(9, 15);
    }
    const double loud = rng.Uniform(0.6, 1.1);
    const double smile = rng.Bernoulli(0.3) ? rng.Uniform(0.1, 0.4) : 0.0;
    const double lateral_bias = rng.Uniform(-0.15, 0.15);
    for (int fr = 0; fr < n; ++fr) {
      size_t k = 0;
      while (k + 1 < keys.size() && keys[k + 1].first <= fr) ++k;
      const double t = k + 1 < keys.size() ? Smooth((fr - keys[k].first) / (keys[k + 1].first - keys[k].first)) : 0.0;
      FaceState& s = states[fr];
      ApplyCombination(face, visemes[keys[k].second], loud * (1 - t), 0.0, &s);
      if (k + 1 < keys.size()) ApplyCombination(face, visemes[keys[k + 1].second], loud * t, 0.0, &s);
      SetGroup(face, "zygomaticus_major", smile, 0.0, &s);
      s.jaw[1] += lateral_bias * s.jaw[0];
      s.jaw = face.ClampJaw(s.jaw);
    }
    AddEyes(face, &states, &rng, 0.8);
    return states;
  }
  SINEW_THROW_INPUT() << "clip kind: expected rom|facs|emotion|speech, got '" << spec.kind << "'";
}

std::vector<FaceState> GeneratePerformance(const SynthFace& face, int frames, uint64_t seed) {
  if (frames < 1) SINEW_THROW_INPUT() << "--frames: expected a positive frame count, got " << frames;
  Random rng = Random(seed).Fork(77);
  std::vector<FaceState> out;
  int index = 0;
  // A different mix from training: longer speech with emotions and actions layered on.
  while (int(out.size()) < frames) {
    ClipSpec spec;
    const double r = rng.Uniform();
    spec.kind = r < 0.5 ? "speech" : r < 0.8 ? "emotion" : "facs";
    spec.frames = std::max(24, int(rng.Uniform(60, 150)));
    spec.variant = rng.UniformInt(40);
    spec.name = "perf_" + std::to_string(index++) + "_" + std::to_string(seed);
    std::vector<FaceState> seg = GenerateClip(face, spec, seed * 31 + 7);
    // Layer a weak emotion on speech for a different mix.
    if (spec.kind == "speech") {
      const auto& emotions = Emotions();
      const Emotion& e = emotions[rng.UniformInt(int(emotions.size()))];
      const double w = rng.Uniform(0.1, 0.4);
      for (FaceState& s : seg) {
        ApplyCombination(face, e, w, 0.0, &s);
        s.jaw = face.ClampJaw(s.jaw);
      }
    }
    // Join smoothly: cross-fade the first 12 frames from the previous state.
    const int fade = std::min<int>(12, seg.size());
    if (!out.empty()) {
      const FaceState prev = out.back();
      for (int k = 0; k < fade; ++k) {
        const double w = Smooth((k + 1.0) / (fade + 1.0));
        FaceState& s = seg[k];
        s.jaw = prev.jaw + w * (s.jaw - prev.jaw);
        s.activation = prev.activation + w * (s.activation - prev.activation);
        s.eye_left = prev.eye_left + w * (s.eye_left - prev.eye_left);
        s.eye_right = prev.eye_right + w * (s.eye_right - prev.eye_right);
      }
    }
    for (FaceState& s : seg) {
      if (int(out.size()) < frames) out.push_back(s);
    }
  }
  return out;
}

}  // namespace sinew::synth
