#include "gesturegru/corpus/corpus.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/test_util.h"
#include "corpus/corpus_test_util.h"
#include "gesturegru/corpus/cache.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"

namespace gesturegru::corpus {
namespace {

namespace fs = std::filesystem;
using testing::raw_representation;
using testing::TempDir;
using testing::write_test_bvh;
using testing::write_test_wav;

std::vector<std::string> names_of(const CorpusListing& l) {
  std::vector<std::string> n;
  for (const auto& t : l.takes) n.push_back(t.name);
  return n;
}

std::vector<std::string> validation_of(const CorpusListing& l) {
  std::vector<std::string> n;
  for (const auto& t : l.takes) {
    if (t.validation) n.push_back(t.name);
  }
  return n;
}

bool any_contains(const std::vector<std::string>& lines, const std::string& needle) {
  for (const auto& l : lines) {
    if (l.find(needle) != std::string::npos) return true;
  }
  return false;
}

CorpusOptions options_for(const TempDir& dir) {
  CorpusOptions o;
  o.folder = dir.path().string();
  return o;
}

TEST(CorpusListing, PairsFilesByStemAndWarnsAboutUnpairedOnes) {
  TempDir dir;
  for (const char* stem : {"b", "a", "e"}) {
    write_test_wav(dir.file(std::string(stem) + ".wav"), 1.0);
    write_test_bvh(dir.file(std::string(stem) + ".bvh"), 1.0);
  }
  write_test_wav(dir.file("lonely.wav"), 1.0);
  write_test_bvh(dir.file("mute.bvh"), 1.0);
  write_file_atomically(dir.file("notes.txt"), std::string("not a take"));
  CorpusOptions o = options_for(dir);
  o.num_validation_takes = 1;
  std::ostringstream log;
  const CorpusListing l = list_corpus(o, log);
  EXPECT_EQ(names_of(l), (std::vector<std::string>{"a", "b", "e"}));
  EXPECT_EQ(l.takes[0].audio_path, dir.file("a.wav"));
  EXPECT_EQ(l.takes[0].motion_path, dir.file("a.bvh"));
  EXPECT_TRUE(l.manifest_path.empty());
  ASSERT_EQ(l.warnings.size(), 2u);
  EXPECT_TRUE(any_contains(l.warnings, "lonely.wav"));
  EXPECT_TRUE(any_contains(l.warnings, "mute.bvh"));
  EXPECT_NE(log.str().find("warning: "), std::string::npos);
  EXPECT_EQ(validation_of(l), (std::vector<std::string>{"e"}));
}

TEST(CorpusListing, MotionOnlyCorpusUsesEveryMotionFile) {
  TempDir dir;
  write_test_wav(dir.file("a.wav"), 1.0);
  write_test_bvh(dir.file("a.bvh"), 1.0);
  write_test_bvh(dir.file("b.bvh"), 1.0);
  write_test_bvh(dir.file("c.bvh"), 1.0);
  CorpusOptions o = options_for(dir);
  o.audio = false;
  o.num_validation_takes = 1;
  std::ostringstream log;
  const CorpusListing l = list_corpus(o, log);
  EXPECT_EQ(names_of(l), (std::vector<std::string>{"a", "b", "c"}));
  EXPECT_TRUE(l.takes[0].audio_path.empty());
  EXPECT_TRUE(l.warnings.empty());
}

TEST(CorpusListing, NoTakesIsADataErrorNamingTheFolder) {
  TempDir dir;
  write_test_wav(dir.file("a.wav"), 1.0);
  std::ostringstream log;
  try {
    list_corpus(options_for(dir), log);
    FAIL() << "expected DataError";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find(dir.path().string()), std::string::npos) << e.what();
  }
  CorpusOptions missing;
  missing.folder = dir.file("nope");
  EXPECT_THROW(list_corpus(missing, log), DataError);
}

TEST(CorpusListing, AmbiguousStemIsRejected) {
  TempDir dir;
  write_test_wav(dir.file("a.wav"), 1.0);
  write_test_wav(dir.file("a.flac"), 1.0);
  write_test_bvh(dir.file("a.bvh"), 1.0);
  std::ostringstream log;
  EXPECT_THROW(list_corpus(options_for(dir), log), DataError);
}

TEST(CorpusListing, DefaultSplitIsTheLastTwoTakesInSortedOrder) {
  TempDir dir;
  for (const char* stem : {"t3", "t1", "t5", "t2", "t4"}) {
    write_test_wav(dir.file(std::string(stem) + ".wav"), 1.0);
    write_test_bvh(dir.file(std::string(stem) + ".bvh"), 1.0);
  }
  std::ostringstream log;
  CorpusOptions o = options_for(dir);
  EXPECT_EQ(validation_of(list_corpus(o, log)), (std::vector<std::string>{"t4", "t5"}));

  o.validation_takes = {"t1", "t3"};
  EXPECT_EQ(validation_of(list_corpus(o, log)), (std::vector<std::string>{"t1", "t3"}));

  o.validation_takes = {"t9"};
  try {
    list_corpus(o, log);
    FAIL() << "expected ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("corpus.validation_takes"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("t9"), std::string::npos) << e.what();
  }
  o.validation_takes = {"t1", "t2", "t3", "t4", "t5"};
  EXPECT_THROW(list_corpus(o, log), ConfigError);

  o.validation_takes.clear();
  o.num_validation_takes = 5;
  try {
    list_corpus(o, log);
    FAIL() << "expected ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("corpus.num_validation_takes"), std::string::npos) << e.what();
  }
  o.num_validation_takes = 0;
  EXPECT_TRUE(validation_of(list_corpus(o, log)).empty());
}

TEST(CorpusListing, ManifestListsTakesWithTheirSplit) {
  TempDir dir;
  fs::create_directories(dir.path() / "audio");
  fs::create_directories(dir.path() / "motion");
  write_test_wav(dir.file("audio/one.wav"), 1.0);
  write_test_bvh(dir.file("motion/one.bvh"), 1.0);
  write_test_wav(dir.file("audio/two.wav"), 1.0);
  write_test_bvh(dir.file("motion/two_mocap.bvh"), 1.0);
  write_test_bvh(dir.file("motion/three.bvh"), 1.0);
  const std::string manifest = dir.file("list.json");
  write_file_atomically(manifest, std::string(R"({
    "format": "gesturegru-corpus", "version": 1,
    "takes": [
      {"name": "two", "audio": "audio/two.wav", "motion": "motion/two_mocap.bvh", "split": "validation"},
      {"name": "one", "audio": "audio/one.wav", "motion": "motion/one.bvh", "split": "train"},
      {"name": "three", "motion": "motion/three.bvh"}
    ]})"));
  CorpusOptions o;
  o.manifest = manifest;
  std::ostringstream log;
  CorpusListing l = list_corpus(o, log);
  EXPECT_EQ(l.manifest_path, manifest);
  EXPECT_EQ(names_of(l), (std::vector<std::string>{"one", "two"}));  // "three" has no audio
  EXPECT_EQ(l.takes[1].motion_path, dir.file("motion/two_mocap.bvh"));
  EXPECT_EQ(validation_of(l), (std::vector<std::string>{"two"}));
  EXPECT_TRUE(any_contains(l.warnings, "three"));

  o.audio = false;
  l = list_corpus(o, log);
  EXPECT_EQ(names_of(l), (std::vector<std::string>{"one", "three", "two"}));
  EXPECT_TRUE(l.takes[0].audio_path.empty());

  // Named validation takes override the manifest's split.
  o.validation_takes = {"one"};
  EXPECT_EQ(validation_of(list_corpus(o, log)), (std::vector<std::string>{"one"}));
}

TEST(CorpusListing, ManifestInTheFolderIsUsedByDefault) {
  TempDir dir;
  SyntheticCorpusOptions s;
  s.out_dir = dir.path().string();
  s.takes = 4;
  s.seconds = 2.0;
  write_synthetic_corpus(s);
  std::ostringstream log;
  const CorpusListing l = list_corpus(options_for(dir), log);
  EXPECT_EQ(l.manifest_path, dir.file("corpus.json"));
  EXPECT_EQ(names_of(l), (std::vector<std::string>{"take_000", "take_001", "take_002", "take_003"}));
  EXPECT_EQ(validation_of(l), (std::vector<std::string>{"take_002", "take_003"}));
}

TEST(CorpusListing, BadManifestsNameTheFileAndPlace) {
  TempDir dir;
  write_test_bvh(dir.file("a.bvh"), 1.0);
  const std::string manifest = dir.file("m.json");
  CorpusOptions o;
  o.manifest = manifest;
  o.audio = false;
  std::ostringstream log;
  auto expect_error = [&](const std::string& text, const std::string& needle) {
    write_file_atomically(manifest, text);
    try {
      list_corpus(o, log);
      ADD_FAILURE() << "expected DataError for " << text;
    } catch (const DataError& e) {
      EXPECT_NE(std::string(e.what()).find(manifest), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expect_error("{\"takes\": [", "byte");
  expect_error("{\"takes\": [{\"motion\": \"a.bvh\", \"colour\": \"red\"}]}", "takes[0].colour");
  expect_error("{\"takes\": [{\"motion\": \"missing.bvh\"}]}", "takes[0].motion");
  expect_error("{\"takes\": [{\"motion\": \"a.bvh\", \"split\": \"test\"}]}", "takes[0].split");
  expect_error("{\"takes\": [{\"audio\": \"a.wav\"}]}", "\"motion\"");
  expect_error("{\"takes\": [{\"motion\": \"a.bvh\"}, {\"motion\": \"a.bvh\"}]}", "twice");
  expect_error("{\"format\": \"other\", \"takes\": []}", "\"format\"");
  expect_error("{\"takes\": []}", "no takes");
  // A number beyond double (nlohmann::json::out_of_range 406, not a parse_error) is bad data too.
  expect_error("{\"takes\": [{\"motion\": \"a.bvh\"}], \"version\": 1e400}", "not valid JSON");
}

TEST(CorpusOptions, ValidateNamesTheKey) {
  CorpusOptions o;
  auto expect_key = [](const CorpusOptions& bad, const std::string& key) {
    try {
      bad.validate();
      ADD_FAILURE() << "expected ConfigError for " << key;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  };
  expect_key(o, "corpus.folder");
  o.folder = "x";
  o.validate();
  CorpusOptions b = o;
  b.fps = 0;
  expect_key(b, "corpus.fps");
  b = o;
  b.num_validation_takes = -1;
  expect_key(b, "corpus.num_validation_takes");
  b = o;
  b.max_length_difference = -1;
  expect_key(b, "corpus.max_length_difference");
  b = o;
  b.validation_takes = {"a", "a"};
  expect_key(b, "corpus.validation_takes");
}

TEST(Reconcile, TrimsToTheShorterAndWarnsAboveTheTolerance) {
  audio::FeatureMatrix a = audio::FeatureMatrix::Ones(150, 3);
  motion::FrameMatrix m = motion::FrameMatrix::Ones(250, 4);
  std::ostringstream log;
  std::vector<std::string> warnings;
  EXPECT_EQ(reconcile_lengths("t", a, m, 50.0, 1.0, log, &warnings), 150);
  EXPECT_EQ(a.rows(), 150);
  EXPECT_EQ(m.rows(), 150);
  EXPECT_EQ(m.cols(), 4);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_NE(warnings[0].find("'t'"), std::string::npos);
  EXPECT_NE(log.str().find("warning:"), std::string::npos);

  // Within a second: trimmed silently.
  a = audio::FeatureMatrix::Ones(200, 3);
  m = motion::FrameMatrix::Ones(160, 4);
  warnings.clear();
  EXPECT_EQ(reconcile_lengths("t", a, m, 50.0, 1.0, log, &warnings), 160);
  EXPECT_EQ(a.rows(), 160);
  EXPECT_TRUE(warnings.empty());

  audio::FeatureMatrix empty(0, 3);
  m = motion::FrameMatrix::Ones(10, 4);
  try {
    reconcile_lengths("quiet", empty, m, 50.0, 1.0, log);
    FAIL() << "expected DataError";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("quiet"), std::string::npos);
  }
  a = audio::FeatureMatrix::Ones(10, 3);
  motion::FrameMatrix no_motion(0, 4);
  EXPECT_THROW(reconcile_lengths("still", a, no_motion, 50.0, 1.0, log), DataError);
}

TEST(CorpusLoad, LoadsPairedTakesAtTheModelRateAndTrims) {
  TempDir dir;
  write_test_wav(dir.file("a.wav"), 3.0);
  write_test_bvh(dir.file("a.bvh"), 3.0, 59.94);
  write_test_wav(dir.file("b.wav"), 3.0);
  write_test_bvh(dir.file("b.bvh"), 5.0, 30.0);  // 2 s longer: warned about and trimmed
  CorpusOptions o = options_for(dir);
  o.num_validation_takes = 1;
  std::ostringstream log;
  const auto rep = raw_representation();
  const Corpus c = Corpus::load(o, audio::LogMelOptions{}, rep, log);
  ASSERT_EQ(c.takes().size(), 2u);
  EXPECT_EQ(c.audio_dim(), 27);
  EXPECT_EQ(c.motion_dim(), rep->dim());
  for (const Take& t : c.takes()) {
    EXPECT_EQ(t.audio.rows(), t.motion.rows()) << t.name;
    EXPECT_EQ(t.audio.cols(), 27);
    EXPECT_EQ(t.motion.cols(), rep->dim());
  }
  EXPECT_EQ(c.takes()[0].num_frames(), 150);  // 3 s at 50 fps (audio: ceil(3 * 50) = 150)
  EXPECT_EQ(c.takes()[1].num_frames(), 150);
  EXPECT_EQ(c.stats().trimmed, 1);
  EXPECT_TRUE(any_contains(c.warnings(), "'b'"));
  EXPECT_EQ(c.training_takes().size(), 1u);
  ASSERT_EQ(c.validation_takes().size(), 1u);
  EXPECT_EQ(c.validation_takes()[0]->name, "b");
  // The motion at 50 fps is the file's motion resampled: frame 0 is the file's frame 0.
  const motion::BvhMotion file = motion::read_bvh(dir.file("a.bvh"));
  EXPECT_NEAR(c.takes()[0].motion(0, 7), file.frames(0, 7), 1e-4);
}

TEST(CorpusLoad, MotionOnlyCorpusHasNoAudio) {
  TempDir dir;
  write_test_bvh(dir.file("a.bvh"), 2.0);
  write_test_bvh(dir.file("b.bvh"), 2.0, 50.0, 1.0);
  CorpusOptions o = options_for(dir);
  o.audio = false;
  o.num_validation_takes = 1;
  std::ostringstream log;
  const Corpus c = Corpus::load(o, audio::LogMelOptions{}, raw_representation(), log);
  ASSERT_EQ(c.takes().size(), 2u);
  EXPECT_FALSE(c.has_audio());
  EXPECT_EQ(c.audio_dim(), 0);
  EXPECT_EQ(c.takes()[0].audio.rows(), 0);
  EXPECT_EQ(c.takes()[0].num_frames(), 100);
  EXPECT_THROW(fit_audio_normalizer(c), ConfigError);
  EXPECT_EQ(fit_motion_normalizer(c).full_dim(), c.motion_dim());
}

TEST(CorpusLoad, NanInMotionIsADataErrorNamingTakeAndFrame) {
  TempDir dir;
  motion::BvhMotion m = testing::make_test_motion(1.0);
  std::string text = motion::format_bvh(m);
  // Replace the 4th value of frame 3 by "nan".
  std::size_t pos = text.find("Frame Time:");
  pos = text.find('\n', pos) + 1;
  for (int line = 0; line < 3; ++line) pos = text.find('\n', pos) + 1;
  for (int value = 0; value < 3; ++value) pos = text.find(' ', pos) + 1;
  const std::size_t end = text.find(' ', pos);
  text.replace(pos, end - pos, "nan");
  write_file_atomically(dir.file("broken.bvh"), text);
  write_test_wav(dir.file("broken.wav"), 1.0);
  CorpusOptions o = options_for(dir);
  o.num_validation_takes = 0;
  std::ostringstream log;
  try {
    Corpus::load(o, audio::LogMelOptions{}, raw_representation(), log);
    FAIL() << "expected DataError";
  } catch (const DataError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("take 'broken'"), std::string::npos) << what;
    EXPECT_NE(what.find("frame 3"), std::string::npos) << what;
  }
}

TEST(CorpusLoad, NonFiniteFeaturesAreReportedWithTakeFrameAndColumn) {
  std::vector<float> v(12, 1.0f);
  v[7] = std::numeric_limits<float>::infinity();
  try {
    check_finite(v.data(), 4, 3, "take7", "motion", {"a", "b", "c"});
    FAIL() << "expected DataError";
  } catch (const DataError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("take7"), std::string::npos) << what;
    EXPECT_NE(what.find("frame 2"), std::string::npos) << what;
    EXPECT_NE(what.find("(b)"), std::string::npos) << what;
    EXPECT_NE(what.find("infinite"), std::string::npos) << what;
  }
  v[7] = 0.0f;
  EXPECT_NO_THROW(check_finite(v.data(), 4, 3, "take7", "motion"));
}

TEST(CorpusLoad, AudioRateMustMatchTheCorpusRate) {
  TempDir dir;
  write_test_wav(dir.file("a.wav"), 1.0);
  write_test_bvh(dir.file("a.bvh"), 1.0);
  CorpusOptions o = options_for(dir);
  o.num_validation_takes = 0;
  audio::LogMelOptions a;
  a.fps = 100.0;
  std::ostringstream log;
  EXPECT_THROW(Corpus::load(o, a, raw_representation(), log), ConfigError);
}

}  // namespace
}  // namespace gesturegru::corpus
