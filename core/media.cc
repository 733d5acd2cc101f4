#include "core/media.h"

#include <dlfcn.h>
#include <unistd.h>

#include <cstdlib>
#include <mutex>
#include <stdexcept>

#include "core/media_module/media_api.h"

namespace sinew {
namespace media {
namespace {

constexpr const char* kModuleName = "libsinew_media.so";

std::string ProgramDir() {
  char buf[4096];
  const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof(buf) - 1);
  if (n <= 0) return "";
  std::string path(buf, size_t(n));
  const size_t slash = path.rfind('/');
  return slash == std::string::npos ? "" : path.substr(0, slash);
}

std::vector<std::string> Candidates() {
  std::vector<std::string> paths;
  if (const char* env = std::getenv("SINEW_MEDIA_MODULE"); env != nullptr && *env != '\0')
    paths.push_back(env);
  const std::string dir = ProgramDir();
  if (!dir.empty()) {
    paths.push_back(dir + "/" + kModuleName);
    paths.push_back(dir + "/../lib/sinew/" + kModuleName);
  }
#ifdef SINEW_MEDIA_MODULE_INSTALL_PATH
  paths.push_back(SINEW_MEDIA_MODULE_INSTALL_PATH);
#endif
#ifdef SINEW_MEDIA_MODULE_BUILD_PATH
  paths.push_back(SINEW_MEDIA_MODULE_BUILD_PATH);
#endif
  return paths;
}

struct Loaded {
  const ModuleApi* api = nullptr;
  std::string path;
  std::string error;  // why it could not be loaded
};

Loaded Load() {
  Loaded loaded;
  std::string tried;
  for (const std::string& path : Candidates()) {
    if (::access(path.c_str(), R_OK) != 0) {
      tried += "\n  " + path + " (absent)";
      continue;
    }
    void* handle = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (handle == nullptr) {
      const char* why = ::dlerror();
      tried += "\n  " + path + " (" + (why ? why : "dlopen failed") + ")";
      continue;
    }
    using Entry = const ModuleApi* (*)();
    const auto entry = reinterpret_cast<Entry>(::dlsym(handle, "sinew_media_module_api"));
    const ModuleApi* api = entry != nullptr ? entry() : nullptr;
    if (api == nullptr || api->size != sizeof(ModuleApi)) {
      tried += "\n  " + path + " (not this build's media module)";
      ::dlclose(handle);
      continue;
    }
    loaded.api = api;
    loaded.path = path;
    return loaded;
  }
  loaded.error = std::string("cannot load sinew's image and video module ") + kModuleName +
                 " (OpenCV imgcodecs, videoio, highgui); it is built beside the sinew program, "
                 "or set SINEW_MEDIA_MODULE to its path. Looked in:" +
                 tried;
  return loaded;
}

const Loaded& Module() {
  static std::once_flag once;
  static Loaded loaded;
  std::call_once(once, [] { loaded = Load(); });
  return loaded;
}

const ModuleApi& Api() {
  const Loaded& m = Module();
  if (m.api == nullptr) throw std::runtime_error(m.error);
  return *m.api;
}

}  // namespace

cv::Mat ReadImage(const std::string& path, int flags) { return Api().read_image(path, flags); }

bool WriteImage(const std::string& path, const cv::Mat& image, const std::vector<int>& params) {
  return Api().write_image(path, image, params);
}

bool EncodeImage(const std::string& ext,
                 const cv::Mat& image,
                 std::vector<unsigned char>* bytes,
                 const std::vector<int>& params) {
  return Api().encode_image(ext, image, bytes, params);
}

// An object the module makes and destroys (its cv::VideoCapture or cv::VideoWriter).
struct ModuleObject {
  ModuleObject(void* (*make)(), void (*destroy)(void*)) : object(make()), destroy(destroy) {}
  ~ModuleObject() { destroy(object); }
  ModuleObject(const ModuleObject&) = delete;
  ModuleObject& operator=(const ModuleObject&) = delete;
  const ModuleApi& api = Api();
  void* object;
  void (*destroy)(void*);
};

struct VideoReader::Impl : ModuleObject {
  Impl() : ModuleObject(Api().reader_new, Api().reader_delete) {}
};

VideoReader::VideoReader() = default;
VideoReader::~VideoReader() = default;
VideoReader::VideoReader(VideoReader&&) noexcept = default;
VideoReader& VideoReader::operator=(VideoReader&&) noexcept = default;

bool VideoReader::Open(const std::string& path) {
  if (!impl_) impl_ = std::make_unique<Impl>();
  return impl_->api.reader_open(impl_->object, path);
}
bool VideoReader::IsOpened() const { return impl_ && impl_->api.reader_is_opened(impl_->object); }
double VideoReader::Get(int property) const {
  return impl_ ? impl_->api.reader_get(impl_->object, property) : 0.0;
}
bool VideoReader::Grab() { return impl_ && impl_->api.reader_grab(impl_->object); }
bool VideoReader::Read(cv::Mat* frame) {
  return impl_ && impl_->api.reader_read(impl_->object, frame);
}
void VideoReader::Release() {
  if (impl_) impl_->api.reader_release(impl_->object);
}

struct VideoWriter::Impl : ModuleObject {
  Impl() : ModuleObject(Api().writer_new, Api().writer_delete) {}
};

VideoWriter::VideoWriter() = default;
VideoWriter::~VideoWriter() = default;
VideoWriter::VideoWriter(VideoWriter&&) noexcept = default;
VideoWriter& VideoWriter::operator=(VideoWriter&&) noexcept = default;

bool VideoWriter::Open(const std::string& path, int fourcc, double fps, cv::Size size, bool color) {
  if (!impl_) impl_ = std::make_unique<Impl>();
  return impl_->api.writer_open(impl_->object, path, fourcc, fps, size, color);
}
bool VideoWriter::IsOpened() const { return impl_ && impl_->api.writer_is_opened(impl_->object); }
void VideoWriter::Write(const cv::Mat& frame) {
  if (impl_) impl_->api.writer_write(impl_->object, frame);
}
void VideoWriter::Release() {
  if (impl_) impl_->api.writer_release(impl_->object);
}

void NamedWindow(const std::string& name, int flags) { Api().named_window(name, flags); }
void ShowImage(const std::string& window, const cv::Mat& image) {
  Api().show_image(window, image);
}
int WaitKey(int delay_ms) { return Api().wait_key(delay_ms); }
void DestroyAllWindows() { Api().destroy_all_windows(); }

std::string ModulePath() {
  Api();
  return Module().path;
}

}  // namespace media
}  // namespace sinew
