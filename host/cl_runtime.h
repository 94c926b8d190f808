#pragma once
// The OpenCL host layer: device choice, one context and queue, and a program cache keyed by
// (kernel file, build options). opencl.hpp's cl:: objects are the RAII wrappers.
#include <CL/opencl.hpp>

#include <cstddef>
#include <atomic>
#include <map>
#include <memory>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace amortile {

struct DeviceEntry {
  std::size_t index;          // position in the flat list that `amortile devices` prints
  std::string platform;
  std::string name;
  std::string type;           // "GPU", "CPU", "accelerator", "other"
  std::string version;
  cl::Platform cl_platform;
  cl::Device cl_device;
  std::string label() const { return platform + ": " + name; }
};

// Every device of every platform. Throws DeviceError (saying what to install) when there is none.
std::vector<DeviceEntry> list_devices();

// Picks by index or by a case-insensitive substring of "platform: device"; an empty selector means
// $AMORTILE_DEVICE, and if that is empty too, the first GPU, else the first CPU, else the first device.
DeviceEntry select_device(const std::string& selector);

class Runtime {
 public:
  explicit Runtime(const std::string& selector = "");
  Runtime(const Runtime&) = delete;
  Runtime& operator=(const Runtime&) = delete;

  // The process-wide runtime (tests, batch): created on first use with the default selector.
  static Runtime& shared();

  const cl::Context& context() const { return context_; }
  cl::CommandQueue& queue() { return queue_; }
  const cl::Device& device() const { return entry_.cl_device; }
  const DeviceEntry& entry() const { return entry_; }
  std::string device_label() const { return entry_.label(); }
  bool is_gpu() const { return entry_.type == "GPU"; }
  std::size_t compute_units() const { return compute_units_; }
  std::size_t max_alloc() const { return max_alloc_; }
  std::size_t global_mem() const { return global_mem_; }
  bool has_int64_atomics() const { return int64_atomics_; }
  // Whether the device's memory is the host's (CPU devices, integrated GPUs): then a buffer made
  // with CL_MEM_USE_HOST_PTR on memory aligned to base_align() bytes can be that memory itself.
  bool host_unified() const { return host_unified_; }
  std::size_t base_align() const { return base_align_; }
  // llvmpipe (Mesa's Rusticl on the CPU) ends any loop after 65535 iterations per work-item
  // (gallivm's LP_MAX_TGSI_LOOP_ITERATIONS), silently: kernels that loop over slices of rows must
  // give each work-item one row there.
  bool short_loops() const { return entry_.name.find("llvmpipe") != std::string::npos; }

  // A device buffer of `bytes` (at least 1), counted in live_buffers() until OpenCL frees it. Every
  // buffer of the project comes from here, so a leak shows as a count that keeps growing.
  // $AMORTILE_DEVICE_MEMORY (a byte count, e.g. 64M) makes the device look that small: global_mem()
  // and max_alloc() report no more, and a buffer that would take the live bytes beyond it fails as
  // an exhausted device does (CL_MEM_OBJECT_ALLOCATION_FAILURE), once the frees of released buffers
  // that OpenCL has in flight have landed (the queue finished, the live bytes still for 200 ms).
  cl::Buffer buffer(cl_mem_flags flags, std::size_t bytes, const void* host = nullptr);
  // A read-write buffer for scratch data a kernel writes before it reads (contents undefined). On a
  // host-unified device from 2 MiB up it is fresh host memory of huge pages (host/large_array.h),
  // used in place: its first touch faults once per 2 MiB, not once per 4 KiB (a 72 MB fill of
  // point buckets took 107-111 ms into a fresh PoCL buffer, 68-70 ms into touched memory).
  cl::Buffer scratch_buffer(std::size_t bytes);
  // Buffers made by buffer() that OpenCL has not freed yet (it frees one once it is released and
  // no enqueued command uses it: call after queue().finish()).
  long live_buffers() const { return live_->buffers.load(); }
  std::size_t live_bytes() const { return live_->bytes.load(); }
  std::size_t program_count() const { return programs_.size(); }

  // A kernel from kernels/<file>, built with `defines` (e.g. "-DAT_OWNER_ATOMIC=1"). The source is
  // shared_types.h + accumulate.h + the file. A build failure throws DeviceError with the build log.
  cl::Kernel kernel(const std::string& file, const std::string& name, const std::string& defines = "");

 private:
  DeviceEntry entry_;
  cl::Context context_;
  cl::CommandQueue queue_;
  std::size_t compute_units_ = 1, max_alloc_ = 0, global_mem_ = 0;
  bool int64_atomics_ = false;
  bool host_unified_ = false;
  std::size_t base_align_ = 128;
  bool correctly_rounded_sqrt_ = false;
  std::map<std::pair<std::string, std::string>, cl::Program> programs_;
  // Shared with the destructor callbacks, which may run after the Runtime is gone: each callback
  // holds its own reference.
  struct Live {
    std::atomic<long> buffers{0};
    std::atomic<std::size_t> bytes{0};
  };
  std::shared_ptr<Live> live_ = std::make_shared<Live>();
  std::size_t memory_limit_ = 0;   // $AMORTILE_DEVICE_MEMORY (0: none)
};

// Turns a cl::Error into a DeviceError with the failing call and the code's name.
[[noreturn]] void rethrow_cl_error(const cl::Error& e, const std::string& what);
const char* cl_error_name(cl_int code);

// `count` values of type T at the start of a device buffer, mapped into host memory for as long as
// this lives (no copy on a device that shares the host's memory: PoCL, integrated GPUs); unmapped
// however its owner's scope ends, since a buffer left mapped would be the next frame's to write.
// `write`: what is written there goes back to the device (a GPU copies it back when unmapped).
template <class T>
class MappedBuffer {
 public:
  MappedBuffer(cl::CommandQueue& q, const cl::Buffer& b, std::size_t count, const std::string& device_label,
               bool write = false)
      : q_(q), b_(b), count_(count) {
    const cl_map_flags flags = write ? CL_MAP_READ | CL_MAP_WRITE : CL_MAP_READ;
    try {
      p_ = static_cast<T*>(q.enqueueMapBuffer(b, CL_TRUE, flags, 0, count * sizeof(T)));
    } catch (const cl::Error& e) {
      rethrow_cl_error(e, "reading the frame back from " + device_label);
    }
  }
  ~MappedBuffer() { clEnqueueUnmapMemObject(q_(), b_(), const_cast<std::remove_const_t<T>*>(p_), 0, nullptr, nullptr); }
  MappedBuffer(const MappedBuffer&) = delete;
  MappedBuffer& operator=(const MappedBuffer&) = delete;
  T* data() const { return p_; }
  std::size_t size() const { return count_; }

 private:
  cl::CommandQueue q_;
  cl::Buffer b_;
  std::size_t count_;
  T* p_ = nullptr;
};

// Sets a kernel's arguments 0, 1, 2, ... in order.
template <class... Args>
void set_args(cl::Kernel& k, const Args&... args) {
  cl_uint i = 0;
  (k.setArg(i++, args), ...);
}

// Pads n up to a multiple of m.
inline std::size_t round_up(std::size_t n, std::size_t m) { return (n + m - 1) / m * m; }

const std::map<std::string, std::string>& embedded_kernels();

}  // namespace amortile
