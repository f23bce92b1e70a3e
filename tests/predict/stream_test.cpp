// Streaming prediction (predict --stream): the stream readers and extractors against their whole-
// file counterparts, bit for bit, and the executable fed through pipes as a live source feeds it.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <sys/ioctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <sstream>
#include <thread>

#include "common/process.h"
#include "common/test_util.h"
#include "common/tiny_model.h"
#include "gesturegru/audio/audio_file.h"
#include "gesturegru/audio/logmel.h"
#include "gesturegru/audio/logmel_stream.h"
#include "gesturegru/audio/pcm_stream.h"
#include "gesturegru/corpus/synthetic.h"
#include "gesturegru/motion/bvh.h"
#include "gesturegru/predict/motion_stream_writer.h"
#include "gesturegru/predict/predictor.h"
#include "gesturegru/predict/stream_predictor.h"
#include "gesturegru/train/trainer.h"
#include "gesturegru/util/atomic_file.h"
#include "gesturegru/util/error.h"
#include "gesturegru/util/npy.h"

namespace gesturegru::predict {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr int kStreamRate = testing::kTinyCorpusRate;

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// Bytes through a real pipe into a PcmStreamReader (a writer thread, as a live source).
std::vector<float> read_through_pipe(const std::string& bytes, const audio::PcmFormat* raw, std::string* error,
                                     audio::PcmFormat* format = nullptr) {
  int fds[2];
  if (::pipe(fds) != 0) throw std::runtime_error("pipe");
  std::thread writer([&] {
    std::size_t done = 0;
    std::mt19937 rng(7);
    while (done < bytes.size()) {  // uneven pieces, as a pipe delivers them
      const std::size_t n = std::min<std::size_t>(bytes.size() - done, 1 + rng() % 3000);
      const ssize_t w = ::write(fds[1], bytes.data() + done, n);
      if (w <= 0) break;
      done += static_cast<std::size_t>(w);
    }
    ::close(fds[1]);
  });
  std::vector<float> samples;
  try {
    audio::PcmStreamReader reader = raw ? audio::PcmStreamReader(fds[0], "pipe", *raw) : audio::PcmStreamReader(fds[0], "pipe");
    while (reader.read(samples, 1000)) {
    }
    if (format) *format = reader.format();
  } catch (const DataError& e) {
    if (!error) throw;
    *error = e.what();
  }
  writer.join();
  ::close(fds[0]);
  return samples;
}

// Replaces a WAV file's RIFF and data sizes by espeak-ng's placeholders.
std::string with_placeholder_sizes(std::string bytes) {
  const std::size_t data = bytes.find("data");
  if (data == std::string::npos) throw std::runtime_error("no data chunk");
  const unsigned char riff[4] = {0x24, 0xF0, 0xFF, 0x7F}, size[4] = {0x00, 0xF0, 0xFF, 0x7F};
  std::memcpy(&bytes[4], riff, 4);
  std::memcpy(&bytes[data + 4], size, 4);
  return bytes;
}

TEST(PcmStream, WavThroughAPipeGivesTheSamplesOfReadAudio) {
  testing::TempDir dir;
  const std::vector<float> mono = audio::make_test_signal(1.3, 22050, 4);
  std::vector<float> stereo(2 * mono.size());
  for (std::size_t i = 0; i < mono.size(); ++i) {
    stereo[2 * i] = mono[i];
    stereo[2 * i + 1] = 0.5f * mono[mono.size() - 1 - i];
  }
  struct Case {
    const char* name;
    int channels;
    audio::AudioEncoding encoding;
  };
  for (const Case& c : {Case{"s16-mono", 1, audio::AudioEncoding::kWavPcm16}, Case{"s16-stereo", 2, audio::AudioEncoding::kWavPcm16},
                        Case{"f32-stereo", 2, audio::AudioEncoding::kWavFloat32}}) {
    const std::string path = dir.file(std::string(c.name) + ".wav");
    audio::write_audio(path, c.channels == 1 ? mono : stereo, c.channels, 22050, c.encoding);
    const audio::AudioClip clip = audio::read_audio(path);
    for (bool placeholder : {false, true}) {
      const std::string bytes = placeholder ? with_placeholder_sizes(read_file(path)) : read_file(path);
      audio::PcmFormat format;
      const std::vector<float> streamed = read_through_pipe(bytes, nullptr, nullptr, &format);
      EXPECT_EQ(format.sample_rate, 22050) << c.name;
      EXPECT_EQ(format.channels, c.channels) << c.name;
      ASSERT_EQ(streamed.size(), clip.samples.size()) << c.name << " placeholder " << placeholder;
      EXPECT_TRUE(streamed == clip.samples) << c.name << " placeholder " << placeholder;
    }
  }
}

TEST(PcmStream, TruncatedAndMalformedStreamsAreDataErrorsAfterTheirWholeFrames) {
  testing::TempDir dir;
  const std::string path = dir.file("a.wav");
  audio::write_wav(path, audio::make_test_signal(0.5, kStreamRate, 2), kStreamRate);
  const std::string bytes = read_file(path);  // exact sizes: 8000 frames
  std::string error;
  // Cut inside the samples: the header's data size is not reached.
  std::vector<float> got = read_through_pipe(bytes.substr(0, bytes.size() - 1001), nullptr, &error);
  EXPECT_NE(error.find("truncated"), std::string::npos) << error;
  EXPECT_EQ(got.size(), (bytes.size() - 1001 - 44) / 2);  // every whole frame before the cut
  // A placeholder size and a cut inside a frame.
  error.clear();
  got = read_through_pipe(with_placeholder_sizes(bytes).substr(0, bytes.size() - 1), nullptr, &error);
  EXPECT_NE(error.find("inside a frame"), std::string::npos) << error;
  EXPECT_EQ(got.size(), 7999u);
  // Not a WAV stream; a header cut short.
  error.clear();
  read_through_pipe("hello, this is not a wav stream at all", nullptr, &error);
  EXPECT_NE(error.find("not a WAV stream"), std::string::npos) << error;
  error.clear();
  read_through_pipe(bytes.substr(0, 30), nullptr, &error);
  EXPECT_NE(error.find("inside the WAV header"), std::string::npos) << error;
  // Raw f32 with a NaN: named by frame.
  std::vector<float> raw(100, 0.25f);
  raw[77] = std::nanf("");
  audio::PcmFormat f32{audio::PcmEncoding::kF32le, kStreamRate, 1};
  error.clear();
  got = read_through_pipe(std::string(reinterpret_cast<const char*>(raw.data()), raw.size() * 4), &f32, &error);
  EXPECT_NE(error.find("frame 77"), std::string::npos) << error;
  EXPECT_EQ(got.size(), 77u);  // the samples before the NaN are appended before the error
}

TEST(LogMelStream, PiecesGiveTheFramesOfTheWholeSignalBitForBit) {
  for (int rate : {16000, 22050, 44100, 11025}) {
    for (double emphasis : {0.0, 0.97}) {
      audio::LogMelOptions options;
      options.pre_emphasis = emphasis;
      const std::vector<float> signal = audio::make_test_signal(2.37, rate, 3);
      const audio::LogMelExtractor whole(options, rate);
      const audio::FeatureMatrix expected = whole.compute(signal);
      audio::LogMelStream stream(options, rate);
      audio::FeatureMatrix got(expected.rows(), expected.cols());
      std::mt19937 rng(static_cast<unsigned>(rate));
      std::size_t done = 0, frames = 0;
      while (done < signal.size()) {
        const std::size_t n = std::min<std::size_t>(signal.size() - done, 1 + rng() % 5000);
        stream.push(signal.data() + done, n);
        done += n;
        while (stream.available() > 0) {
          ASSERT_LT(frames, static_cast<std::size_t>(expected.rows()));
          stream.next(got.row(static_cast<Eigen::Index>(frames++)).data());
        }
        // A frame is given only once its whole window has arrived.
        if (frames > 0) {
          EXPECT_LE(whole.frame_start_sample(frames - 1) + whole.window_length(), static_cast<long long>(done));
        }
      }
      EXPECT_LT(frames, static_cast<std::size_t>(expected.rows()));  // the last frames need the end
      stream.finish();
      while (stream.available() > 0) stream.next(got.row(static_cast<Eigen::Index>(frames++)).data());
      ASSERT_EQ(frames, static_cast<std::size_t>(expected.rows())) << rate;
      EXPECT_TRUE(got == expected) << rate << " Hz, pre-emphasis " << emphasis;
    }
  }
}

// The tiny corpus and speech model of tests/common/tiny_model.h (the predict suite's), shared by the suite.
class StreamTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new std::string(
        (fs::temp_directory_path() / ("gesturegru-stream-suite-" + std::to_string(::getpid()))).string());
    testing::write_tiny_corpus(*root_ + "/corpus");
    testing::train_tiny_model(train::Task::kSpeech, *root_ + "/corpus", model(), 120);
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(*root_, ec);
    delete root_;
  }
  static std::string model() { return *root_ + "/speech"; }

  static Predictor predictor(int hop, int encode_batch = 1, const std::string& join = "crossfade", int join_blend = 0) {
    config::PredictOptions options;
    options.hop = hop;
    options.encode_batch = encode_batch;
    options.join = config::parse_window_join(join);
    options.join_blend = join_blend;
    return Predictor(model::load_trained_model(model()), options);
  }

  static std::string* root_;
};
std::string* StreamTest::root_ = nullptr;

// Collects the frames and checks they come in order.
struct Collect : MotionSink {
  motion::FrameMatrix all;
  std::vector<long long> firsts;
  void write(const motion::FrameMatrix& frames, long long first) override {
    EXPECT_EQ(first, all.rows());
    firsts.push_back(first);
    all.conservativeResize(all.rows() + frames.rows(), frames.cols());
    all.bottomRows(frames.rows()) = frames;
  }
};

// What a stream of `predictor` does with 2 s of test signal pushed in 10 ms pieces (160 samples,
// as a live source delivers them), before finish(): the windows it ran and the frames it wrote.
struct LivePushes {
  std::vector<StreamWindow> windows;
  long long frames_written = 0;
};
LivePushes push_live(Predictor& predictor) {
  const std::vector<float> signal = audio::make_test_signal(2.0, kStreamRate, 5);
  StreamPredictor stream(predictor, kStreamRate);
  Collect sink;
  LivePushes out;
  stream.on_window = [&](const StreamWindow& w) { out.windows.push_back(w); };
  for (std::size_t done = 0; done < signal.size(); done += 160) {
    stream.push(signal.data() + done, std::min<std::size_t>(160, signal.size() - done), sink);
  }
  EXPECT_FALSE(stream.finished());
  out.frames_written = stream.frames_written();
  return out;
}

TEST_F(StreamTest, StreamedFramesEqualOfflinePredictionBitForBit) {
  // Lengths around the window sizes of the tiny model (Te 30, To 6): less than one window, exactly
  // one, and takes of several windows; hops without overlap and with overlaps, joined by
  // cross-fades or by each window's newest frames (without and with a blend at the joins).
  struct Case {
    int hop;
    std::string join;
    int blend;
  };
  for (const Case& c : {Case{0, "crossfade", 0}, Case{4, "crossfade", 0}, Case{3, "crossfade", 0},
                        Case{0, "newest", 2}, Case{4, "newest", 0}, Case{2, "newest", 0}, Case{2, "newest", 2},
                        Case{1, "newest", 1}}) {
    const int hop = c.hop;
    SCOPED_TRACE("join " + c.join + " blend " + std::to_string(c.blend));
    Predictor offline = predictor(hop, 1, c.join, c.blend);
    Predictor live = predictor(hop, 1, c.join, c.blend);
    for (double seconds : {0.05, 0.1, 0.12, 0.61, 3.3}) {
      const std::vector<float> signal = audio::make_test_signal(seconds, kStreamRate, 11);
      const audio::FeatureMatrix features = offline.features(audio::AudioClip{"x", kStreamRate, 1, signal});
      const motion::FrameMatrix expected = offline.predict(features);
      StreamPredictor stream(live, kStreamRate);
      Collect sink;
      std::mt19937 rng(static_cast<unsigned>(seconds * 100 + hop));
      std::size_t done = 0;
      while (done < signal.size()) {
        const std::size_t n = std::min<std::size_t>(signal.size() - done, 1 + rng() % 2000);
        stream.push(signal.data() + done, n, sink);
        done += n;
      }
      stream.finish(sink);
      ASSERT_EQ(sink.all.rows(), expected.rows()) << "hop " << hop << ", " << seconds << " s";
      EXPECT_TRUE(sink.all == expected) << "hop " << hop << ", " << seconds << " s: max difference "
                                        << (sink.all - expected).cwiseAbs().maxCoeff();
      EXPECT_EQ(stream.windows_run(), offline.window_count(static_cast<int>(features.rows())));
    }
  }
}

// The rest gate's steady seconds reach back further than a window's audio (3 s against the tiny
// model's 0.6 s): the stream keeps them, and speech followed by steady noise (the gate rests after
// 3 s of it) streams as predict() gives it, at each join and hop.
TEST_F(StreamTest, SteadyNoiseRestsAsInOfflinePrediction) {
  std::vector<float> signal = audio::make_test_signal(2.0, kStreamRate, 7);
  std::mt19937 noise(2);
  std::uniform_real_distribution<float> uniform(-0.05f, 0.05f);
  for (int i = 0; i < 7 * kStreamRate; ++i) signal.push_back(uniform(noise));
  for (const auto& [hop, join] : {std::pair{0, "crossfade"}, std::pair{3, "crossfade"}, std::pair{2, "newest"}}) {
    SCOPED_TRACE(std::string("join ") + join + " hop " + std::to_string(hop));
    Predictor offline = predictor(hop, 1, join), live = predictor(hop, 1, join);
    const motion::FrameMatrix expected = offline.predict(offline.features(audio::AudioClip{"x", kStreamRate, 1, signal}));
    // The gate rests at the end (the frames stop changing), so the comparison covers it.
    const auto T = expected.rows();
    ASSERT_GT(T, 60);
    EXPECT_EQ((expected.bottomRows(30) - expected.middleRows(T - 31, 30)).cwiseAbs().maxCoeff(), 0.0f);
    StreamPredictor stream(live, kStreamRate);
    Collect sink;
    for (std::size_t done = 0; done < signal.size(); done += 160) {
      stream.push(signal.data() + done, std::min<std::size_t>(160, signal.size() - done), sink);
    }
    stream.finish(sink);
    ASSERT_EQ(sink.all.rows(), T);
    EXPECT_TRUE(sink.all == expected) << "max difference " << (sink.all - expected).cwiseAbs().maxCoeff();
  }
}

TEST_F(StreamTest, FramesOfAWindowAreWrittenBeforeLaterAudioArrives) {
  Predictor live = predictor(0);
  const model::TrainedModel& m = live.model();
  const int To = m.model_config.decoder_steps;
  const std::vector<StreamWindow> windows = push_live(live).windows;
  ASSERT_GT(windows.size(), 3u);
  // Window k ran as soon as audio frame k To + To - 1 was complete: its window of samples ends
  // 12.5 ms after that frame's centre (16 kHz: 200 samples), within one 160-sample push.
  const audio::LogMelExtractor extractor(m.config.audio, kStreamRate);
  for (const StreamWindow& w : windows) {
    const long long needed = extractor.frame_start_sample(static_cast<std::size_t>(w.index * To + To - 1)) +
                             extractor.window_length();
    EXPECT_GE(w.samples_seen, needed) << w.index;
    EXPECT_LT(w.samples_seen, needed + 160) << w.index;
    EXPECT_EQ(w.first_frame, static_cast<long long>(w.index) * To);
    EXPECT_EQ(w.frames, To);
  }
}

// Join "newest": window k writes frames [k h + To - h, k h + To) (window 0: [0, To)) as soon as
// its audio is complete, so a frame waits for at most h frames of audio, not for To.
TEST_F(StreamTest, NewestJoinWritesEachWindowsNewestFramesAtOnce) {
  const int hop = 2;
  Predictor live = predictor(hop, 1, "newest", 1);
  const model::TrainedModel& m = live.model();
  const int To = m.model_config.decoder_steps;
  ASSERT_LT(hop, To);
  const LivePushes newest = push_live(live);
  const std::vector<StreamWindow>& windows = newest.windows;
  ASSERT_GT(windows.size(), 10u);
  const audio::LogMelExtractor extractor(m.config.audio, kStreamRate);
  for (const StreamWindow& w : windows) {
    // Window k ran once audio frame k h + To - 1 was complete, and wrote up to that frame.
    const long long last = static_cast<long long>(w.index) * hop + To - 1;
    const long long needed = extractor.frame_start_sample(static_cast<std::size_t>(last)) + extractor.window_length();
    EXPECT_GE(w.samples_seen, needed) << w.index;
    EXPECT_LT(w.samples_seen, needed + 160) << w.index;
    EXPECT_EQ(w.first_frame + w.frames, last + 1) << w.index;
    EXPECT_EQ(w.frames, w.index == 0 ? To : hop) << w.index;
  }
  // The cross-fade of the same hop holds each frame back until the last window covering it ran.
  Predictor faded = predictor(hop);
  const LivePushes held = push_live(faded);
  ASSERT_EQ(held.windows.size(), windows.size());
  EXPECT_EQ(held.frames_written + To - hop, newest.frames_written);
}

TEST_F(StreamTest, OfflineEncoderBatchesDifferOnlyByRounding) {
  // predict's default batches of 32 encoders round the products differently from the stream's
  // single window: not the same bits, the same motion to well under a thousandth of a degree here.
  Predictor offline = predictor(0, 0);
  Predictor live = predictor(0);
  const std::vector<float> signal = audio::make_test_signal(6.0, kStreamRate, 8);
  const motion::FrameMatrix expected = offline.predict(offline.features(audio::AudioClip{"x", kStreamRate, 1, signal}));
  StreamPredictor stream(live, kStreamRate);
  Collect sink;
  stream.push(signal.data(), signal.size(), sink);
  stream.finish(sink);
  ASSERT_EQ(sink.all.rows(), expected.rows());
  EXPECT_LT((sink.all - expected).cwiseAbs().maxCoeff(), 1e-3);
}

// ---------------------------------------------------------------------------------------------
// The executable through pipes.

struct Child {
  pid_t pid = -1;
  int in = -1;   // its standard input (write end)
  int out = -1;  // its standard output (read end)
  std::string err_file;
};

Child spawn(const std::vector<std::string>& args, const std::string& err_file) {
  int in[2], out[2];
  if (::pipe(in) != 0 || ::pipe(out) != 0) throw std::runtime_error("pipe");
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::dup2(in[0], 0);
    ::dup2(out[1], 1);
    const int err = ::open(err_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(err, 2);
    ::close(in[1]);
    ::close(out[0]);
    std::vector<char*> argv;
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  ::close(in[0]);
  ::close(out[1]);
  ::signal(SIGPIPE, SIG_IGN);
  return Child{pid, in[1], out[0], err_file};
}

// Reads from `fd` until `stop(text)` holds or the stream ends; a 120 s guard against a hang (a
// deadlock guard, not a speed check).
bool read_until(int fd, std::string& text, const std::function<bool(const std::string&)>& stop) {
  char buf[65536];
  while (!stop(text)) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 120000) <= 0) return false;
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n <= 0) return stop(text);
    text.append(buf, static_cast<std::size_t>(n));
  }
  return true;
}

void write_all(int fd, const std::string& bytes) {
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n <= 0) return;
    done += static_cast<std::size_t>(n);
  }
}

int wait_exit(pid_t pid) {
  int status = 0;
  ::waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

std::string predict_bin() { return testing::bin_dir() + "/predict"; }

int count_lines(const std::string& text) { return static_cast<int>(std::count(text.begin(), text.end(), '\n')); }

// The BVH frame lines (after the "Frames:" and "Frame Time:" lines).
std::string after_frames_line(const std::string& bvh) {
  const std::size_t at = bvh.find("Frame Time:");
  return at == std::string::npos ? "" : bvh.substr(bvh.find('\n', at) + 1);
}

// The offline BVH of `wav` with predict's --encode-batch 1 (the stream's encoder arithmetic).
std::string offline_bvh(const std::string& model, const std::string& wav, const std::string& out_dir,
                        const std::string& extra = "") {
  const std::string command = predict_bin() + " --model " + model + " --out-dir " + out_dir +
                              " --encode-batch 1 --quiet " + extra + " " + wav;
  if (testing::run_shell(command).exit_code != 0) return "";
  return read_file((fs::path(out_dir) / (fs::path(wav).stem().string() + ".bvh")).string());
}

bool have_espeak() { return testing::have_program("espeak-ng"); }

TEST_F(StreamTest, EspeakPipeGivesTheOfflineBvhFramesBeforeTheInputCloses) {
  // espeak-ng is a declared dependency (tools/setup.sh): missing, the test fails.
  ASSERT_TRUE(have_espeak()) << "espeak-ng not installed: run tools/setup.sh (Debian package espeak-ng)";
  testing::TempDir dir;
  const std::string text = "Speech drives the gestures while it is still arriving. Four seconds of context.";
  const std::string wav = dir.file("speech.wav");
  ASSERT_EQ(testing::run_process({"/usr/bin/env", "espeak-ng", "--stdout", text}, wav, "/dev/null").exit_code, 0);
  const std::string bytes = read_file(wav);
  ASSERT_GT(bytes.size(), 20000u);
  const audio::AudioClip clip = audio::read_audio(wav);  // placeholder sizes: read to the end

  // Fed through the child's standard input: the first half, then (after frames have come out)
  // the rest and the end of the input.
  Child child = spawn({predict_bin(), "--model", model(), "--stream", "--format", "bvh", "--frames-unknown-ok",
                       "--threads", "1", "--quiet"},
                      dir.file("err"));
  // A thread feeds the input (the output may fill its pipe before the input is all taken).
  std::atomic<bool> frames_seen{false};
  std::thread feed([&] {
    write_all(child.in, bytes.substr(0, bytes.size() / 2));
    while (!frames_seen) ::usleep(1000);
    write_all(child.in, bytes.substr(bytes.size() / 2));
    ::close(child.in);
  });
  std::string out;
  const bool got_frames = read_until(child.out, out, [](const std::string& t) {
    const std::size_t at = t.find("Frame Time:");
    return at != std::string::npos && count_lines(t.substr(at)) >= 3;  // header + 2 frame lines
  });
  EXPECT_TRUE(got_frames) << "no frames while the input is open: " << out.size() << " bytes";
  frames_seen = true;  // only now does the rest of the input, and its end, follow
  read_until(child.out, out, [](const std::string&) { return false; });
  feed.join();
  ::close(child.out);
  EXPECT_EQ(wait_exit(child.pid), 0) << read_file(dir.file("err"));
  EXPECT_NE(out.find(std::string("Frames: ") + kBvhUnknownFrames + "\n"), std::string::npos);

  const std::string offline = offline_bvh(model(), wav, dir.file("offline"));
  ASSERT_FALSE(offline.empty());
  EXPECT_EQ(out.substr(0, out.find("Frames:")), offline.substr(0, offline.find("Frames:")));  // the same header
  const std::string streamed_frames = after_frames_line(out), offline_frames = after_frames_line(offline);
  EXPECT_EQ(count_lines(streamed_frames), count_lines(offline_frames));
  EXPECT_GT(count_lines(streamed_frames), 100);
  EXPECT_TRUE(streamed_frames == offline_frames) << "streamed frame lines differ from predict's file";

  // The plain shell pipeline, jsonl: one header line and one line per frame.
  const std::string jsonl = dir.file("speech.jsonl");
  ASSERT_EQ(testing::run_shell("espeak-ng --stdout \"" + text + "\" 2>/dev/null | " + predict_bin() + " --model " +
                               model() + " --stream --format jsonl --quiet > " + jsonl)
                .exit_code,
            0);
  std::ifstream lines(jsonl);
  std::string line;
  ASSERT_TRUE(std::getline(lines, line));
  const json header = json::parse(line);
  EXPECT_EQ(header["format"], "gesturegru-motion-stream");
  EXPECT_EQ(header["fps"], 50.0);
  int frames = 0;
  while (std::getline(lines, line)) {
    const json frame = json::parse(line);
    EXPECT_EQ(frame["frame"], frames);
    EXPECT_EQ(frame["values"].size(), header["columns"].size());
    ++frames;
  }
  EXPECT_EQ(frames, count_lines(offline_frames));
  EXPECT_EQ(frames, static_cast<int>(audio::LogMelExtractor(audio::LogMelOptions{}, clip.sample_rate)
                                         .num_frames(clip.samples.size())));
}

TEST_F(StreamTest, RawPcmAt16And48kHzEqualsTheOfflinePrediction) {
  testing::TempDir dir;
  struct Case {
    int rate, channels;
    const char* raw;
  };
  for (const Case& c : {Case{16000, 1, "s16le"}, Case{48000, 2, "f32le"}}) {
    const std::vector<float> mono = audio::make_test_signal(3.1, c.rate, 6);
    std::vector<float> interleaved(mono.size() * static_cast<std::size_t>(c.channels));
    for (std::size_t i = 0; i < mono.size(); ++i) {
      for (int ch = 0; ch < c.channels; ++ch) interleaved[i * c.channels + ch] = ch == 0 ? mono[i] : 0.3f * mono[i];
    }
    // The same samples as a WAV file for the offline prediction and as raw bytes for the stream.
    const std::string wav = dir.file(std::string("raw-") + c.raw + ".wav");
    std::string raw;
    if (std::string(c.raw) == "s16le") {
      audio::write_audio(wav, interleaved, c.channels, c.rate, audio::AudioEncoding::kWavPcm16);
      const std::string bytes = read_file(wav);
      raw = bytes.substr(bytes.find("data") + 8);
    } else {
      audio::write_audio(wav, interleaved, c.channels, c.rate, audio::AudioEncoding::kWavFloat32);
      raw.assign(reinterpret_cast<const char*>(interleaved.data()), interleaved.size() * sizeof(float));
    }
    write_file_atomically(dir.file("in.raw"), raw);
    const std::string out = dir.file("out.bvh");
    const std::string command = predict_bin() + " --model " + model() + " --stream --raw " + c.raw + " --rate " +
                                std::to_string(c.rate) + " --channels " + std::to_string(c.channels) +
                                " --format bvh --frames-unknown-ok --quiet --out " + out + " < " + dir.file("in.raw");
    ASSERT_EQ(testing::run_shell(command).exit_code, 0) << command;
    const std::string offline = offline_bvh(model(), wav, dir.file(std::string("offline-") + c.raw));
    ASSERT_FALSE(offline.empty());
    const std::string streamed = read_file(out);
    EXPECT_EQ(count_lines(after_frames_line(streamed)), count_lines(after_frames_line(offline))) << c.rate;
    EXPECT_TRUE(after_frames_line(streamed) == after_frames_line(offline)) << c.rate << " Hz " << c.raw;
  }
}

TEST_F(StreamTest, TruncatedStreamExitsTwoAfterEveryCompleteFrame) {
  testing::TempDir dir;
  const std::string wav = dir.file("take.wav");
  audio::write_wav(wav, audio::make_test_signal(4.0, kStreamRate, 9), kStreamRate);  // exact header sizes
  const std::string bytes = read_file(wav);
  write_file_atomically(dir.file("cut.wav"), bytes.substr(0, bytes.size() * 6 / 10 + 1));  // inside a sample, too
  const std::string out = dir.file("out.bvh"), err = dir.file("err");
  const testing::ProcessResult r = testing::run_shell(predict_bin() + " --model " + model() +
                                                     " --stream --format bvh --frames-unknown-ok --out " + out + " < " +
                                                     dir.file("cut.wav"),
                                                     "/dev/null", err);
  ASSERT_EQ(r.signal, 0);
  EXPECT_EQ(r.exit_code, 2) << read_file(err);
  EXPECT_NE(read_file(err).find("truncated"), std::string::npos) << read_file(err);
  // The frames written are the offline prediction's first frames (their windows read only audio
  // before the cut): every window completed before the cut, none invented after it.
  const std::string streamed = after_frames_line(read_file(out));
  const std::string offline = after_frames_line(offline_bvh(model(), wav, dir.file("offline")));
  const int written = count_lines(streamed);
  const int To = 6;
  const long long samples_before_cut = (static_cast<long long>(bytes.size() * 6 / 10 + 1) - 44) / 2;
  const audio::LogMelExtractor extractor(audio::LogMelOptions{}, kStreamRate);
  int complete_windows = 0;  // windows whose last audio frame's samples all came before the cut
  while (extractor.frame_start_sample(static_cast<std::size_t>(complete_windows * To + To - 1)) +
             extractor.window_length() <= samples_before_cut) {
    ++complete_windows;
  }
  EXPECT_EQ(written, complete_windows * To);
  EXPECT_GT(written, 0);
  EXPECT_EQ(streamed, offline.substr(0, streamed.size()));
}

TEST_F(StreamTest, SlowReaderLosesNoFramesAndSigintStopsAfterTheWindow) {
  testing::TempDir dir;
  const std::string wav = dir.file("long.wav");
  audio::write_wav(wav, audio::make_test_signal(30.0, kStreamRate, 12), kStreamRate);
  const std::string bytes = with_placeholder_sizes(read_file(wav));
  const std::string offline = after_frames_line(offline_bvh(model(), wav, dir.file("offline")));
  ASSERT_GT(offline.size(), 200000u);  // far more than a pipe buffer (64 KB)
  {
    // The reader takes nothing until the output pipe is full (the writer then blocks instead of
    // dropping frames, and stops taking input), then reads everything.
    Child child = spawn({predict_bin(), "--model", model(), "--stream", "--format", "bvh", "--frames-unknown-ok",
                         "--quiet"},
                        dir.file("err1"));
    std::thread feed([&] {
      write_all(child.in, bytes);
      ::close(child.in);
    });
    // Wait until the child is blocked in write(2) on its full output pipe (x86-64 syscall 1 in
    // /proc/PID/syscall) with frames queued: a hang guard of 120 s, not a speed check.
    int queued = 0;
    bool blocked = false;
    for (int i = 0; i < 120000 && !blocked; ++i) {
      ::usleep(1000);
      ::ioctl(child.out, FIONREAD, &queued);
      std::ifstream syscall("/proc/" + std::to_string(child.pid) + "/syscall");
      std::string number;
      syscall >> number;
      blocked = number == "1" && queued > 16384;
    }
    EXPECT_TRUE(blocked) << "the child never blocked on its full output pipe (" << queued << " bytes queued)";
    std::string out;
    read_until(child.out, out, [](const std::string&) { return false; });
    feed.join();
    ::close(child.out);
    EXPECT_EQ(wait_exit(child.pid), 0) << read_file(dir.file("err1"));
    EXPECT_TRUE(after_frames_line(out) == offline) << count_lines(after_frames_line(out)) << " of "
                                                  << count_lines(offline) << " frame lines";
  }
  {
    // SIGINT while the input is open: exit 130 after the window in progress; the frames written
    // are a prefix of the offline prediction, whole lines only.
    Child child = spawn({predict_bin(), "--model", model(), "--stream", "--format", "bvh", "--frames-unknown-ok",
                         "--quiet"},
                        dir.file("err2"));
    std::thread feed([&] { write_all(child.in, bytes.substr(0, bytes.size() / 3)); });  // the input stays open
    std::string out;
    read_until(child.out, out, [](const std::string& t) { return count_lines(after_frames_line(t)) >= 12; });
    ::kill(child.pid, SIGINT);
    read_until(child.out, out, [](const std::string&) { return false; });
    ::close(child.out);
    feed.join();
    ::close(child.in);
    EXPECT_EQ(wait_exit(child.pid), 130) << read_file(dir.file("err2"));
    const std::string frames = after_frames_line(out);
    EXPECT_GE(count_lines(frames), 12);
    EXPECT_LT(count_lines(frames), count_lines(offline));
    EXPECT_EQ(frames, offline.substr(0, frames.size()));
    EXPECT_EQ(frames.back(), '\n');
  }
}

TEST_F(StreamTest, CommandLineChecks) {
  testing::TempDir dir;
  auto run = [&](const std::string& args) {
    return testing::run_shell(predict_bin() + " --model " + model() + " " + args).exit_code;
  };
  EXPECT_EQ(run("--stream --format bvh"), 1);  // the Frames: placeholder must be accepted
  EXPECT_EQ(run("--stream --format npy"), 1);
  EXPECT_EQ(run("--stream --raw s24le --rate 16000 --channels 1"), 1);
  EXPECT_EQ(run("--stream --raw s16le --channels 1"), 1);  // no --rate
  EXPECT_EQ(run("--stream --rate 16000"), 1);              // --rate without --raw
  EXPECT_EQ(run("--stream --fps 60 --format jsonl"), 1);
  EXPECT_EQ(run("--out-dir " + dir.file("x") + " --format jsonl " + dir.file("a.wav")), 1);  // a stream format for files
  EXPECT_EQ(run("--stream --format jsonl"), 2);  // empty input: no WAV header
}

}  // namespace
}  // namespace gesturegru::predict
