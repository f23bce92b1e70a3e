// Cutting paired recordings into corpus takes (corpus/cut.h): piece counts, exact samples and
// frames, the merged manifest, errors; the real ZEGGS pairs when GESTUREGRU_REALDATA is set.
#include <gtest/gtest.h>

#include <filesystem>

#include "common/test_util.h"
#include "corpus/corpus_test_util.h"
#include "gesturegru/audio/audio_file.h"
#include "gesturegru/corpus/corpus.h"
#include "gesturegru/corpus/cut.h"
#include "gesturegru/motion/bvh.h"
#include "gesturegru/motion/pose_import.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru::corpus {
namespace {

namespace fs = std::filesystem;

using testing::error_of;

TEST(Cut, PieceCountIsTheOneNearestTheMiddleOfTheRange) {
  const CutOptions o;  // 10 to 20 s
  EXPECT_EQ(piece_count(121.43, o, "t"), 8);  // 15.18 s
  EXPECT_EQ(piece_count(129.98, o, "t"), 9);  // 14.44 s (8 would give 16.25)
  EXPECT_EQ(piece_count(10.0, o, "t"), 1);
  EXPECT_EQ(piece_count(20.0, o, "t"), 1);
  EXPECT_EQ(piece_count(25.0, o, "t"), 2);
  EXPECT_EQ(piece_count(40.0, o, "t"), 3);    // 13.3 s beats 20 s
  EXPECT_NE(error_of<DataError>([&] { piece_count(9.5, o, "take 'x'"); }).find("take 'x': lasts 9.500 s, shorter than --min-seconds 10.000 s"),
            std::string::npos);
  CutOptions narrow;
  narrow.min_seconds = 10;
  narrow.max_seconds = 12;
  EXPECT_NE(error_of<DataError>([&] { piece_count(13.0, narrow, "t"); }).find("cannot be cut into equal pieces"), std::string::npos);
  narrow.max_seconds = 5;
  EXPECT_NE(error_of<ConfigError>([&] { narrow.validate(); }).find("--max-seconds"), std::string::npos);
}

// A 16 kHz mono PCM16 take of `seconds` (tone) and a 50 fps BVH of `motion_seconds`.
void write_pair(const testing::TempDir& dir, const std::string& stem, double seconds, double motion_seconds) {
  testing::write_test_wav(dir.file(stem + ".wav"), seconds);
  motion::write_bvh(dir.file(stem + ".bvh"), testing::make_test_motion(motion_seconds, 50.0, seconds));
}

TEST(Cut, PiecesHoldTheSourceSamplesAndFramesAndTheManifestMerges) {
  testing::TempDir dir;
  write_pair(dir, "a", 45.0, 45.1);  // motion slightly longer: the audio's 45 s is cut
  write_pair(dir, "b", 31.0, 31.0);
  const std::string out = dir.file("corpus");
  CutOptions o;
  const CutResult ra = cut_paired_take(dir.file("a.wav"), dir.file("a.bvh"), out, o);
  ASSERT_EQ(ra.pieces.size(), 3u);  // 15 s each
  EXPECT_NEAR(ra.source_seconds, 45.0, 1e-9);
  const audio::AudioClip source = audio::read_audio(dir.file("a.wav"));
  const motion::BvhMotion source_motion = motion::read_bvh(dir.file("a.bvh"));
  long frames = 0, samples = 0;
  for (const CutPiece& p : ra.pieces) {
    EXPECT_EQ(p.first_frame, frames);
    EXPECT_EQ(p.first_sample, samples);
    EXPECT_NEAR(p.seconds, 15.0, 1e-9);
    const audio::AudioClip a = audio::read_audio(out + "/" + p.name + ".wav");
    ASSERT_EQ(static_cast<long>(a.samples.size()), p.samples) << p.name;
    EXPECT_EQ(a.sample_rate, 16000);
    EXPECT_TRUE(std::equal(a.samples.begin(), a.samples.end(), source.samples.begin() + p.first_sample)) << p.name;
    const motion::BvhMotion m = motion::read_bvh(out + "/" + p.name + ".bvh");
    ASSERT_EQ(m.num_frames(), p.frames);
    EXPECT_EQ(m.frames, source_motion.frames.middleRows(p.first_frame, p.frames)) << p.name;
    EXPECT_EQ(m.skeleton.num_channels(), source_motion.skeleton.num_channels());
    frames += p.frames;
    samples += p.samples;
  }
  EXPECT_EQ(frames, 45 * 50);
  EXPECT_EQ(samples, 45 * 16000);
  EXPECT_EQ(ra.pieces[0].name, "a_00");
  EXPECT_EQ(ra.manifest_takes, (std::vector<std::string>{"a_00", "a_01", "a_02"}));

  // The second take merges: 2 pieces of 15.5 s; the last two in name order are validation.
  const CutResult rb = cut_paired_take(dir.file("b.wav"), dir.file("b.bvh"), out, o);
  EXPECT_EQ(rb.pieces.size(), 2u);
  EXPECT_EQ(rb.manifest_takes, (std::vector<std::string>{"a_00", "a_01", "a_02", "b_00", "b_01"}));
  // Cutting a again (here with one validation take) replaces its pieces instead of adding them.
  o.validation_takes = 1;
  cut_paired_take(dir.file("a.wav"), dir.file("a.bvh"), out, o);
  const nlohmann::json manifest = read_json_file(out + "/corpus.json", "manifest");
  ASSERT_EQ(manifest["takes"].size(), 5u);
  EXPECT_EQ(manifest["takes"][4]["name"], "b_01");
  EXPECT_EQ(manifest["takes"][4]["split"], "validation");
  EXPECT_EQ(manifest["takes"][3]["split"], "train");
  EXPECT_EQ(manifest["takes"][0]["audio"], "a_00.wav");

  // The corpus loader reads what the cutter wrote.
  CorpusOptions co;
  co.folder = out;
  std::ostringstream log;
  const CorpusListing listing = list_corpus(co, log);
  ASSERT_EQ(listing.takes.size(), 5u);
  EXPECT_TRUE(listing.takes[4].validation);
  EXPECT_FALSE(listing.takes[3].validation);
  for (const auto& entry : fs::directory_iterator(out)) {
    EXPECT_EQ(entry.path().string().find(".tmp"), std::string::npos) << "left behind: " << entry.path();
  }
}

TEST(Cut, ErrorsForMismatchedAndShortTakes) {
  testing::TempDir dir;
  write_pair(dir, "far", 30.0, 28.0);
  write_pair(dir, "short", 8.0, 8.0);
  const CutOptions o;
  const std::string far = error_of<DataError>([&] { cut_paired_take(dir.file("far.wav"), dir.file("far.bvh"), dir.file("out"), o); });
  EXPECT_NE(far.find("far.wav' + '"), std::string::npos) << far;
  EXPECT_NE(far.find("the audio lasts 30.000 s and the motion 28.000 s, more than corpus.max_length_difference (1.000 s) apart"),
            std::string::npos) << far;
  CutOptions loose;
  loose.max_length_difference = 3;
  EXPECT_EQ(cut_paired_take(dir.file("far.wav"), dir.file("far.bvh"), dir.file("out"), loose).source_seconds, 28.0);
  const std::string shorter = error_of<DataError>([&] { cut_paired_take(dir.file("short.wav"), dir.file("short.bvh"), dir.file("out2"), o); });
  EXPECT_NE(shorter.find("lasts 8.000 s, shorter than --min-seconds"), std::string::npos) << shorter;
  EXPECT_FALSE(fs::exists(dir.file("out2/corpus.json")));
  EXPECT_NE(error_of<DataError>([&] { cut_paired_take(dir.file("short.wav"), dir.file("missing.bvh"), dir.file("out2"), o); })
                .find("missing.bvh"),
            std::string::npos);
  write_file_atomically(dir.file("out/corpus.json"), "{\"takes\": 3}");
  EXPECT_NE(error_of<DataError>([&] { cut_paired_take(dir.file("far.wav"), dir.file("far.bvh"), dir.file("out"), loose); })
                .find("expected an object with a \"takes\" array"),
            std::string::npos);
}

// The two ZEGGS pairs (MANIFEST.md, pairs/) through pose2bvh and cut into one corpus.
TEST(Cut, RealZeggsPairsMakeOneCorpus) {
  GESTUREGRU_REALDATA_FILE(npy1, "pairs/001_Neutral_0_x_1_0.npy");
  GESTUREGRU_REALDATA_FILE(wav1, "pairs/001_Neutral_0_x_1_0.wav");
  GESTUREGRU_REALDATA_FILE(npy3, "pairs/003_Neutral_2_x_1_0.npy");
  GESTUREGRU_REALDATA_FILE(wav3, "pairs/003_Neutral_2_x_1_0.wav");
  testing::TempDir dir;
  motion::PoseImportOptions po;
  po.parents = {0, 0, 1, 2, 3, 4, 2, 6, 7};
  po.fps = 60;
  po.position_scale = 100;
  motion::write_bvh(dir.file("001_Neutral_0_x_1_0.bvh"), motion::read_pose_array(npy1, po));
  motion::write_bvh(dir.file("003_Neutral_2_x_1_0.bvh"), motion::read_pose_array(npy3, po));
  const std::string out = dir.file("corpus");
  const CutResult r1 = cut_paired_take(wav1, dir.file("001_Neutral_0_x_1_0.bvh"), out, CutOptions{});
  ASSERT_EQ(r1.pieces.size(), 8u);
  const audio::AudioClip source = audio::read_audio(wav1);
  long frames = 0, samples = 0;
  for (const CutPiece& p : r1.pieces) {
    EXPECT_GE(p.seconds, 15.1);
    EXPECT_LE(p.seconds, 15.2);
    const audio::AudioClip a = audio::read_audio(out + "/" + p.name + ".wav");
    ASSERT_EQ(static_cast<long>(a.samples.size()), p.samples);
    EXPECT_TRUE(std::equal(a.samples.begin(), a.samples.end(), source.samples.begin() + p.first_sample)) << p.name;
    EXPECT_EQ(p.first_sample, std::lround(p.first_frame * 16000.0 / 60.0));
    frames += p.frames;
    samples += p.samples;
  }
  EXPECT_EQ(frames, 7286);  // the whole take: 7286 frames at 60 fps = 121.43 s, the WAV's length
  EXPECT_NEAR(samples / 16000.0, 7286 / 60.0, 1.0 / 16000);
  EXPECT_NEAR(r1.source_seconds, 7286 / 60.0, 1e-9);

  const CutResult r3 = cut_paired_take(wav3, dir.file("003_Neutral_2_x_1_0.bvh"), out, CutOptions{});
  EXPECT_EQ(r3.pieces.size(), 9u);  // 129.98 s: 14.44 s pieces
  ASSERT_EQ(r3.manifest_takes.size(), 17u);
  CorpusOptions co;
  co.folder = out;
  std::ostringstream log;
  const CorpusListing listing = list_corpus(co, log);
  ASSERT_EQ(listing.takes.size(), 17u);
  EXPECT_EQ(listing.takes[15].name, "003_Neutral_2_x_1_0_07");
  EXPECT_TRUE(listing.takes[15].validation && listing.takes[16].validation && !listing.takes[14].validation);
  // The loader takes the corpus as it is: model-rate frames of audio and motion, no warning.
  co.cache = false;
  const Corpus corpus = Corpus::load(co, audio::LogMelOptions{}, motion::RepresentationOptions{}, log);
  EXPECT_EQ(corpus.training_takes().size(), 15u);
  EXPECT_EQ(corpus.validation_takes().size(), 2u);
  EXPECT_TRUE(corpus.warnings().empty()) << corpus.warnings().front();
  for (const Take& t : corpus.takes()) {
    const double seconds = t.name.rfind("001", 0) == 0 ? r1.pieces[0].seconds : r3.pieces[0].seconds;
    EXPECT_NEAR(t.num_frames(), 50 * seconds, 2) << t.name;
  }
  std::cout << "001: " << r1.pieces.size() << " takes of " << r1.pieces[0].seconds << " s; 003: " << r3.pieces.size()
            << " takes of " << r3.pieces[0].seconds << " s (" << r3.source_seconds << " s)\n";
}

}  // namespace
}  // namespace gesturegru::corpus
