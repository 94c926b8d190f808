#include "host/cl_runtime.h"

#include "host/parse.h"

#include <algorithm>
#include <chrono>
#include <cctype>
#include <cstdlib>
#include <memory>
#include <thread>

#include "host/error.h"
#include "host/large_array.h"

namespace amortile {

const char* cl_error_name(cl_int code) {
  switch (code) {
    case CL_DEVICE_NOT_FOUND: return "CL_DEVICE_NOT_FOUND";
    case CL_MEM_OBJECT_ALLOCATION_FAILURE: return "CL_MEM_OBJECT_ALLOCATION_FAILURE";
    case CL_OUT_OF_RESOURCES: return "CL_OUT_OF_RESOURCES";
    case CL_OUT_OF_HOST_MEMORY: return "CL_OUT_OF_HOST_MEMORY";
    case CL_BUILD_PROGRAM_FAILURE: return "CL_BUILD_PROGRAM_FAILURE";
    case CL_INVALID_VALUE: return "CL_INVALID_VALUE";
    case CL_INVALID_BUFFER_SIZE: return "CL_INVALID_BUFFER_SIZE";
    case CL_INVALID_KERNEL_ARGS: return "CL_INVALID_KERNEL_ARGS";
    case CL_INVALID_WORK_GROUP_SIZE: return "CL_INVALID_WORK_GROUP_SIZE";
    case CL_INVALID_GLOBAL_WORK_SIZE: return "CL_INVALID_GLOBAL_WORK_SIZE";
    case CL_INVALID_ARG_SIZE: return "CL_INVALID_ARG_SIZE";
    case -1001: return "CL_PLATFORM_NOT_FOUND_KHR";
    default: return "an OpenCL error";
  }
}

void rethrow_cl_error(const cl::Error& e, const std::string& what) {
  std::string msg = what + ": " + e.what() + " failed with " + cl_error_name(e.err()) + " (" +
                    std::to_string(e.err()) + ")";
  if (e.err() == CL_MEM_OBJECT_ALLOCATION_FAILURE || e.err() == CL_OUT_OF_RESOURCES ||
      e.err() == CL_INVALID_BUFFER_SIZE)
    msg += "; the device ran out of memory: try a smaller --size or another --device";
  throw DeviceError(msg);
}

static const char* kNoPlatform =
    "no OpenCL platform found: install an OpenCL driver, e.g. `apt-get install pocl-opencl-icd` for the "
    "CPU (or your GPU vendor's ICD), and check that /etc/OpenCL/vendors lists it";

std::vector<DeviceEntry> list_devices() {
  std::vector<cl::Platform> platforms;
  try {
    cl::Platform::get(&platforms);
  } catch (const cl::Error&) {
    throw DeviceError(kNoPlatform);
  }
  if (platforms.empty()) throw DeviceError(kNoPlatform);
  std::vector<DeviceEntry> out;
  for (auto& p : platforms) {
    std::vector<cl::Device> devices;
    try {
      p.getDevices(CL_DEVICE_TYPE_ALL, &devices);
    } catch (const cl::Error&) {
      continue;   // a platform without devices
    }
    for (auto& d : devices) {
      DeviceEntry e;
      e.index = out.size();
      e.platform = p.getInfo<CL_PLATFORM_NAME>();
      e.name = d.getInfo<CL_DEVICE_NAME>();
      e.version = d.getInfo<CL_DEVICE_VERSION>();
      cl_device_type t = d.getInfo<CL_DEVICE_TYPE>();
      e.type = (t & CL_DEVICE_TYPE_GPU) ? "GPU" : (t & CL_DEVICE_TYPE_CPU) ? "CPU"
             : (t & CL_DEVICE_TYPE_ACCELERATOR) ? "accelerator" : "other";
      e.cl_platform = p;
      e.cl_device = d;
      // The names end in a NUL on some platforms.
      for (std::string* s : {&e.platform, &e.name, &e.version}) {
        if (auto z = s->find('\0'); z != std::string::npos) s->resize(z);
        while (!s->empty() && s->back() == ' ') s->pop_back();
      }
      out.push_back(std::move(e));
    }
  }
  if (out.empty()) throw DeviceError(kNoPlatform);
  return out;
}

static std::string lower(std::string s) {
  for (char& c : s) c = (char)std::tolower((unsigned char)c);
  return s;
}

DeviceEntry select_device(const std::string& selector_in) {
  std::string selector = selector_in;
  if (selector.empty()) {
    const char* env = std::getenv("AMORTILE_DEVICE");
    if (env) selector = env;
  }
  std::vector<DeviceEntry> devices;
  try {
    devices = list_devices();
  } catch (const cl::Error&) {
    throw DeviceError(kNoPlatform);
  }
  if (selector.empty()) {
    for (auto& d : devices) if (d.type == "GPU") return d;
    for (auto& d : devices) if (d.type == "CPU") return d;
    return devices.front();
  }
  bool numeric = std::all_of(selector.begin(), selector.end(), [](char c) { return std::isdigit((unsigned char)c); });
  if (numeric) {
    std::size_t i = std::stoul(selector);
    if (i < devices.size()) return devices[i];
  } else {
    for (auto& d : devices)
      if (lower(d.label()).find(lower(selector)) != std::string::npos) return d;
  }
  std::string list;
  for (auto& d : devices) list += "\n  " + std::to_string(d.index) + ": " + d.label();
  throw InputError("--device '" + selector + "' matches no OpenCL device; the devices are:" + list +
                   "\n(give an index or part of a name; `amortile devices` lists them)");
}

Runtime::Runtime(const std::string& selector) : entry_(select_device(selector)) {
  try {
    context_ = cl::Context(entry_.cl_device);
    queue_ = cl::CommandQueue(context_, entry_.cl_device);
    compute_units_ = entry_.cl_device.getInfo<CL_DEVICE_MAX_COMPUTE_UNITS>();
    max_alloc_ = entry_.cl_device.getInfo<CL_DEVICE_MAX_MEM_ALLOC_SIZE>();
    global_mem_ = entry_.cl_device.getInfo<CL_DEVICE_GLOBAL_MEM_SIZE>();
    host_unified_ = entry_.cl_device.getInfo<CL_DEVICE_HOST_UNIFIED_MEMORY>() == CL_TRUE;
    base_align_ = std::max<std::size_t>(1, entry_.cl_device.getInfo<CL_DEVICE_MEM_BASE_ADDR_ALIGN>() / 8);
    if (const char* m = std::getenv("AMORTILE_DEVICE_MEMORY"); m && *m) {
      memory_limit_ = parse_bytes("AMORTILE_DEVICE_MEMORY", m);
      if (memory_limit_ == 0) throw InputError("AMORTILE_DEVICE_MEMORY 0: give a byte count above 0, or unset it");
      global_mem_ = std::min(global_mem_, memory_limit_);
      max_alloc_ = std::min(max_alloc_, memory_limit_);
    }
    std::string ext = entry_.cl_device.getInfo<CL_DEVICE_EXTENSIONS>();
    int64_atomics_ = ext.find("cl_khr_int64_base_atomics") != std::string::npos;
    cl_device_fp_config fp = entry_.cl_device.getInfo<CL_DEVICE_SINGLE_FP_CONFIG>();
    correctly_rounded_sqrt_ = (fp & CL_FP_CORRECTLY_ROUNDED_DIVIDE_SQRT) != 0;
  } catch (const cl::Error& e) {
    rethrow_cl_error(e, "creating an OpenCL context on " + entry_.label());
  }
}

Runtime& Runtime::shared() {
  static std::unique_ptr<Runtime> rt(new Runtime(""));
  return *rt;
}

namespace {
struct FreedNote {
  std::shared_ptr<void> live;   // keeps the counters alive
  std::atomic<long>* buffers;
  std::atomic<std::size_t>* bytes;
  std::size_t size;
};
void CL_CALLBACK buffer_freed(cl_mem, void* data) {
  auto* note = static_cast<FreedNote*>(data);
  --*note->buffers;
  *note->bytes -= note->size;
  delete note;
}
void CL_CALLBACK host_memory_freed(cl_mem, void* data) { delete static_cast<std::shared_ptr<void>*>(data); }
}  // namespace

cl::Buffer Runtime::buffer(cl_mem_flags flags, std::size_t bytes, const void* host) {
  bytes = std::max<std::size_t>(1, bytes);
  if (memory_limit_ && live_->bytes.load() + bytes > memory_limit_) {
    // PoCL frees released buffers asynchronously (under load, later): wait for the frees in flight
    // before calling the simulated device full, until the live bytes have held still for 200 ms
    // (2 s at most), so that the limit does not depend on the machine's load.
    queue_.finish();
    const auto start = std::chrono::steady_clock::now();
    auto still_since = start;
    std::size_t seen = live_->bytes.load();
    while (seen + bytes > memory_limit_) {
      const auto now = std::chrono::steady_clock::now();
      if (now - still_since > std::chrono::milliseconds(200) || now - start > std::chrono::seconds(2))
        throw cl::Error(CL_MEM_OBJECT_ALLOCATION_FAILURE, "clCreateBuffer (beyond $AMORTILE_DEVICE_MEMORY)");
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
      const std::size_t b = live_->bytes.load();
      if (b != seen) still_since = std::chrono::steady_clock::now();
      seen = b;
    }
  }
  cl::Buffer b(context_, flags, bytes, const_cast<void*>(host));
  auto* note = new FreedNote{live_, &live_->buffers, &live_->bytes, bytes};
  ++live_->buffers;
  live_->bytes += bytes;
  const cl_int err = clSetMemObjectDestructorCallback(b(), buffer_freed, note);
  if (err != CL_SUCCESS) {
    --live_->buffers;
    live_->bytes -= bytes;
    delete note;
    throw cl::Error(err, "clSetMemObjectDestructorCallback");
  }
  return b;
}

cl::Buffer Runtime::scratch_buffer(std::size_t bytes) {
  bytes = std::max<std::size_t>(1, bytes);
  if (!host_unified_ || bytes < (std::size_t(2) << 20)) return buffer(CL_MEM_READ_WRITE, bytes);
  std::shared_ptr<void> memory;
  try {
    memory = large_alloc(bytes);
  } catch (const std::bad_alloc&) {
    return buffer(CL_MEM_READ_WRITE, bytes);
  }
  cl::Buffer b = buffer(CL_MEM_READ_WRITE | CL_MEM_USE_HOST_PTR, bytes, memory.get());
  auto* keep = new std::shared_ptr<void>(memory);
  const cl_int err = clSetMemObjectDestructorCallback(b(), host_memory_freed, keep);
  if (err != CL_SUCCESS) {
    delete keep;   // `memory` is freed on return: release b first (no command has used it)
    b = cl::Buffer();
    throw cl::Error(err, "clSetMemObjectDestructorCallback");
  }
  return b;
}

cl::Kernel Runtime::kernel(const std::string& file, const std::string& name, const std::string& defines) {
  auto key = std::make_pair(file, defines);
  auto it = programs_.find(key);
  if (it == programs_.end()) {
    const auto& files = embedded_kernels();
    auto f = files.find(file);
    if (f == files.end()) throw DeviceError("internal: no embedded kernel file '" + file + "'");
    std::string source = files.at("shared_types.h") + "\n" + files.at("accumulate.h") + "\n" + f->second;
    // Divide and sqrt must round correctly for the kernels to match their CPU twins bit for bit.
    std::string options = "-cl-std=CL1.2 " + defines;
    if (correctly_rounded_sqrt_) options += " -cl-fp32-correctly-rounded-divide-sqrt";
    cl::Program program(context_, source);
    try {
      program.build(std::vector<cl::Device>{entry_.cl_device}, options.c_str());
    } catch (const cl::Error& e) {
      std::string log;
      try { log = program.getBuildInfo<CL_PROGRAM_BUILD_LOG>(entry_.cl_device); } catch (...) {}
      // The first errors say what is wrong; a cascade of thousands says no more.
      constexpr std::size_t kMaxLog = 8000;
      if (log.size() > kMaxLog)
        log = log.substr(0, kMaxLog) + "\n... (" + std::to_string(log.size() - kMaxLog) + " more bytes of build log)";
      throw DeviceError("kernel file kernels/" + file + " failed to build on " + entry_.label() +
                        " with options '" + options + "'; build log:\n" + log);
    }
    it = programs_.emplace(key, program).first;
  }
  try {
    return cl::Kernel(it->second, name.c_str());
  } catch (const cl::Error& e) {
    rethrow_cl_error(e, "creating kernel " + name + " from kernels/" + file);
  }
}

}  // namespace amortile
