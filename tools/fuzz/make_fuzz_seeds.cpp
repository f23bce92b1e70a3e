// make-fuzz-seeds OUT: writes small valid inputs for every fuzz target into OUT/<target>/ (the
// committed tools/fuzz/corpus was made this way): tiny BVH, C3D and WAV files, configs, and a
// checkpoint of a real two-step training run on a one-second synthetic corpus.
#include <cmath>
#include <filesystem>
#include <limits>
#include <iostream>

#include "gesturegru/audio/audio_file.h"
#include "gesturegru/corpus/synthetic.h"
#include "gesturegru/motion/bvh.h"
#include "gesturegru/motion/c3d.h"
#include "gesturegru/model/checkpoint.h"
#include "gesturegru/train/trainer.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

namespace fs = std::filesystem;
using namespace gesturegru;

namespace {

const char* kTinyBvh =
    "HIERARCHY\n"
    "ROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
    "  JOINT Spine\n  {\n    OFFSET 0 10 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "    End Site\n    {\n      OFFSET 0 5 0\n    }\n  }\n}\n"
    "MOTION\nFrames: 3\nFrame Time: 0.02\n"
    "0 90 0 0 0 0 1 2 3\n0.5 90.25 -1 10 -20 30 4 5 6\n1 90.5 -2 -179.5 89.9 0.001 7 8 9\n";

const char* kPositionsOnlyBvh =
    "HIERARCHY\nROOT root\n{\n\tOFFSET 1.5 -2 3e-2\n\tCHANNELS 3 Xposition Yposition Zposition\n}\n"
    "MOTION\nFrames: 2\nFrame Time: 0.0333333\n1 2 3\n+4 5e1 -6\n";

void put(const fs::path& dir, const std::string& name, const std::string& bytes) {
  fs::create_directories(dir);
  write_file_atomically((dir / name).string(), bytes);
}

std::string c3d_seed(int frames, int points, double rate) {
  std::vector<std::string> labels;
  for (int p = 0; p < points; ++p) labels.push_back("M" + std::to_string(p));
  Eigen::MatrixXd positions(frames, 3 * points);
  for (int f = 0; f < frames; ++f) {
    for (int c = 0; c < 3 * points; ++c) positions(f, c) = 10.0 * f + c;
  }
  if (frames > 1 && points > 0) positions(1, 0) = std::numeric_limits<double>::quiet_NaN();  // a gap
  motion::c3d::File file = motion::c3d::make_point_file(labels, positions, rate);
  return motion::c3d::format_c3d(file);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: make-fuzz-seeds OUT\n";
    return 1;
  }
  const fs::path out = argv[1];
  try {
    put(out / "bvh", "tiny.bvh", kTinyBvh);
    put(out / "bvh", "positions.bvh", kPositionsOnlyBvh);

    put(out / "c3d", "points.c3d", c3d_seed(4, 2, 100.0));
    put(out / "c3d", "empty.c3d", c3d_seed(0, 1, 50.0));

    const fs::path scratch = fs::temp_directory_path() / "gesturegru-fuzz-seeds";
    fs::create_directories(scratch);
    std::vector<float> mono(400), stereo(2 * 100);
    for (std::size_t i = 0; i < mono.size(); ++i) mono[i] = 0.5f * std::sin(0.05f * static_cast<float>(i));
    for (std::size_t i = 0; i < stereo.size(); ++i) stereo[i] = (i % 7) * 0.1f - 0.3f;
    audio::write_wav((scratch / "a.wav").string(), mono, 8000);
    put(out / "audio", "pcm16-8k.wav", read_file((scratch / "a.wav").string()));
    audio::write_audio((scratch / "b.wav").string(), stereo, 2, 16000, audio::AudioEncoding::kWavFloat32);
    put(out / "audio", "float-stereo-16k.wav", read_file((scratch / "b.wav").string()));

    put(out / "config", "nested.json",
        R"({"comment": "seed", "model": {"hidden": 8, "encoder_steps": 10, "decoder_steps": 5},)"
        R"( "optim": {"kind": "adam", "learning_rate": 0.001}, "train": {"freeze": ["decoder"]}})");
    put(out / "config", "dotted.json",
        R"({"model.hidden": 16, "corpus.audio": false, "corpus.validation_takes": ["a", "b"],)"
        R"( "audio.window": "hann", "train.iterations": 10})");
    put(out / "config", "mini-pretrain.json", read_file(std::string(GESTUREGRU_FUZZ_SOURCE_DIR) + "/configs/mini/pretrain-motion.json"));

    // A real run: 2 steps on 3 takes of 2.5 s, 8 GRU units. Checkpoint seeds start with the flag
    // byte of run_checkpoint (odd: recompute the checksum after mutating).
    corpus::SyntheticCorpusOptions synth;
    synth.out_dir = (scratch / "corpus").string();
    synth.takes = 3;
    synth.seconds = 2.5;
    synth.validation_takes = 1;
    synth.sample_rate = 8000;
    corpus::write_synthetic_corpus(synth);
    config::ConfigLayers layers(train::task_defaults(train::Task::kMotion));
    fs::remove_all(scratch / "run");
    layers.add_json({{"model", {{"hidden", 8}, {"encoder_steps", 10}, {"decoder_steps", 5}}},
                     {"corpus", {{"folder", synth.out_dir}, {"num_validation_takes", 1}, {"audio", false},
                                 {"cache", false}}},
                     {"train", {{"out", (scratch / "run").string()}, {"iterations", 2}, {"batch_size", 2},
                                {"eval_every", 1}, {"eval_windows", 2}, {"checkpoint_every", 0}, {"quiet", true}}}},
                    "make-fuzz-seeds");
    train::run_training(layers.resolve(), train::Task::kMotion);
    put(out / "checkpoint", "run-latest.ckpt", "\x01" + read_file((scratch / "run" / model::kLatestCheckpoint).string()));
    model::Checkpoint small;
    small.header = {{"note", "hand-made"}};
    small.tensors.push_back({"param/w", 2, 3, {1, 2, 3, 4, 5, 6}});
    small.tensors.push_back({"optim/m/w", 1, 1, {0.5f}});
    put(out / "checkpoint", "tensors-only.ckpt", "\x01" + model::encode_checkpoint(small));
    fs::remove_all(scratch);
  } catch (const std::exception& e) {
    std::cerr << "make-fuzz-seeds: " << e.what() << "\n";
    return exit_code(e);
  }
  return 0;
}
