#include "gesturegru/model/trained_model.h"

#include <cstdint>

#include "gesturegru/motion/expmap_representation.h"
#include "gesturegru/util/error.h"
#include "gesturegru/util/options.h"

namespace gesturegru::model {

using nlohmann::json;

namespace {

const json& require(const json& object, const char* key, const std::string& path) {
  if (!object.is_object() || !object.contains(key)) {
    throw DataError("checkpoint '" + path + "': header has no \"" + key + "\"");
  }
  return object[key];
}

long long require_integer(const json& object, const char* key, const std::string& path, long long min,
                          long long max) {
  const json& v = require(object, key, path);
  // get<long long> of an unsigned above 2^63 would wrap: compare as unsigned first.
  const bool too_large_unsigned =
      v.is_number_unsigned() && v.get<unsigned long long>() > static_cast<unsigned long long>(max);
  if (!v.is_number_integer() || too_large_unsigned || v.get<long long>() < min || v.get<long long>() > max) {
    throw DataError("checkpoint '" + path + "': header \"" + key + "\" = " + v.dump() + ", expected an integer in [" +
                    std::to_string(min) + ", " + std::to_string(max) + "]");
  }
  return v.get<long long>();
}

int require_int(const json& object, const char* key, const std::string& path) {
  return static_cast<int>(require_integer(object, key, path, INT32_MIN, INT32_MAX));
}

// The header's fields into `out`. nlohmann::json exceptions (a value of an unexpected type that
// the checks here do not look at) are left to the caller.
void read_header(TrainedModel& out) {
  const json& header = out.checkpoint.header;
  const std::string& path = out.path;
  if (!header.contains("format") || header["format"] != kCheckpointFormatName) {
    throw DataError("checkpoint '" + path + "': header \"format\" is not \"" + kCheckpointFormatName + "\"");
  }
  try {
    out.config = config::config_from_json(require(header, "config", path), "checkpoint '" + path + "' config");
  } catch (const ConfigError& e) {
    // A config this build does not understand (e.g. from a newer version) is bad data here.
    throw DataError(e.what());
  }
  out.model_config = model_section_from_json(require(header, "model", path), path);
  out.representation = motion::representation_from_json(require(header, "representation", path));
  const json& normalisation = require(header, "normalisation", path);
  out.motion_normalizer =
      corpus::Normalizer::from_json(require(normalisation, "motion", path), path + " normalisation.motion");
  if (normalisation.contains("audio") && !normalisation["audio"].is_null()) {
    out.audio_normalizer = corpus::Normalizer::from_json(normalisation["audio"], path + " normalisation.audio");
  }
  if (out.motion_normalizer.full_dim() != out.representation->dim() ||
      out.motion_normalizer.model_dim() != out.model_config.motion_dim) {
    throw DataError("checkpoint '" + path + "': motion normalisation (" +
                    std::to_string(out.motion_normalizer.full_dim()) + " -> " +
                    std::to_string(out.motion_normalizer.model_dim()) + " dims) does not fit the representation (" +
                    std::to_string(out.representation->dim()) + ") and model (" +
                    std::to_string(out.model_config.motion_dim) + ")");
  }
  if (out.model_config.arrangement != nn::Arrangement::kMotionPretrain &&
      out.audio_normalizer.model_dim() != out.model_config.input_dim) {
    throw DataError("checkpoint '" + path + "': audio normalisation keeps " +
                    std::to_string(out.audio_normalizer.model_dim()) + " dims, the model reads " +
                    std::to_string(out.model_config.input_dim));
  }
  out.iteration = require_integer(header, "iteration", path, 0, INT64_MAX);
  if (header.contains("pose_range") && !header["pose_range"].is_null()) {
    out.pose_range = metrics::PoseRange::from_json(header["pose_range"], "checkpoint '" + path + "'");
    if (const auto* expmap = dynamic_cast<const motion::ExpmapRepresentation*>(out.representation.get());
        !expmap || static_cast<int>(expmap->skeleton().joints.size()) != out.pose_range->num_joints()) {
      throw DataError("checkpoint '" + path + "': pose range has " + std::to_string(out.pose_range->num_joints()) +
                      " joints, which does not fit the representation's skeleton");
    }
  }
}

// "model.hidden" -> "hidden".
std::string name_in_section(const util::OptionSpec<nn::Seq2SeqConfig>& spec) {
  return spec.key.substr(std::string(nn::Seq2SeqConfig::kSection).size() + 1);
}

}  // namespace

json model_keys_json(const nn::Seq2SeqConfig& c) {
  json keys = json::object();
  const auto registry = util::registered_options<nn::Seq2SeqConfig>();
  for (const auto& spec : registry.specs()) keys[name_in_section(spec)] = spec.get(c);
  return keys;
}

json model_section_json(const nn::Seq2SeqConfig& c) {
  json section = model_keys_json(c);
  section["input_dim"] = c.input_dim;
  section["motion_dim"] = c.motion_dim;
  return section;
}

nn::Seq2SeqConfig model_section_from_json(const json& model, const std::string& path) {
  nn::Seq2SeqConfig c;
  const auto registry = util::registered_options<nn::Seq2SeqConfig>();
  for (const auto& spec : registry.specs()) {
    const std::string name = name_in_section(spec);
    if (spec.type == util::OptionType::kInt) {
      spec.set(c, require_int(model, name.c_str(), path));
      continue;
    }
    try {  // the arrangement, by name
      spec.set(c, require(model, name.c_str(), path).get<std::string>());
    } catch (const std::exception& e) {
      throw DataError("checkpoint '" + path + "': model " + name + ": " + e.what());
    }
  }
  c.input_dim = require_int(model, "input_dim", path);
  c.motion_dim = require_int(model, "motion_dim", path);
  try {
    c.validate();
  } catch (const ConfigError& e) {
    throw DataError("checkpoint '" + path + "': model: " + e.what());
  }
  return c;
}

bool same_model(const nn::Seq2SeqConfig& a, const nn::Seq2SeqConfig& b) {
  return model_section_json(a) == model_section_json(b);
}

TrainedModel load_trained_model(const std::string& run_or_checkpoint, const char* preferred) {
  TrainedModel out;
  out.path = resolve_checkpoint(run_or_checkpoint, preferred);
  out.checkpoint = read_checkpoint(out.path);
  try {
    read_header(out);
  } catch (const json::exception& e) {
    throw DataError("checkpoint '" + out.path + "': header has a value of an unexpected type: " + e.what());
  }
  out.model = std::make_unique<nn::Seq2Seq<float>>(out.model_config);
  restore_tensors(out.checkpoint, "param/", out.model->parameters(), out.path);
  return out;
}

}  // namespace gesturegru::model
