#include "jobs/results_file.hpp"

#include <sys/stat.h>

#include "engine/config.hpp"
#include "engine/hdf5_util.hpp"
#include "engine/trajectory_file.hpp"

namespace slipfork {
namespace {

using h5::Handle;

// The one list of result columns: reading, writing and creating walk it.
template <class R, class Ints, class Doubles, class Int32s>
void for_each_column(R& r, Ints&& ints, Doubles&& doubles, Int32s&& int32s) {
  ints("slip", r.slip);
  ints("fork_step", r.fork_step);
  doubles("t", r.t);
  int32s("kind", r.kind);
  int32s("shape", r.shape);
  doubles("alpha", r.alpha);
  doubles("omega", r.omega);
  doubles("tau", r.tau);
  ints("k", r.k);
  doubles("dx_top", r.dx_top);
  doubles("dz_top", r.dz_top);
  doubles("response", r.response);
}

void write_slips(hid_t file, const std::vector<SlipRecord>& slips) {
  if (h5::exists(file, "slips")) H5Ldelete(file, "slips", H5P_DEFAULT);
  Handle g = h5::create_group(file, "slips");
  std::vector<std::int64_t> index;
  std::vector<double> t0, t1, size;
  for (const auto& s : slips) {
    index.push_back(s.index);
    t0.push_back(s.t_start);
    t1.push_back(s.t_end);
    size.push_back(s.size);
  }
  h5::write_vector(g, "index", index);
  h5::write_vector(g, "t_start", t0);
  h5::write_vector(g, "t_end", t1);
  h5::write_vector(g, "size", size);
}

void write_failed(hid_t file, const std::vector<FailedTask>& failed) {
  if (h5::exists(file, "failed")) H5Ldelete(file, "failed", H5P_DEFAULT);
  Handle g = h5::create_group(file, "failed");
  std::vector<std::int64_t> slip, step;
  std::string messages;
  for (const auto& f : failed) {
    slip.push_back(f.slip);
    step.push_back(f.fork_step);
    messages += f.message + "\n";
  }
  h5::write_vector(g, "slip", slip);
  h5::write_vector(g, "fork_step", step);
  h5::write_string_attribute(g, "messages", messages);
}

}  // namespace

ResultsContent read_results(const std::string& path) {
  h5::QuietErrors quiet;
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw InputError(path + ": no such file");
  if (H5Fis_hdf5(path.c_str()) <= 0) throw InputError(path + ": not an HDF5 file (expected slipfork sweep results)");
  const hid_t id = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (id < 0) throw InputError(path + ": cannot be read as HDF5 (truncated or damaged)");
  Handle file(id, H5Fclose, "open " + path);
  ResultsContent c;
  try {
    if (h5::read_string_attribute(file, "format") != kResultsFormat) throw h5::Error("format");
    if (h5::read_attribute<std::int32_t>(file, "format_version") != kResultsFormatVersion)
      throw InputError(path + ": results format version is not " + std::to_string(kResultsFormatVersion));
    c.job_text = h5::read_string_attribute(file, "job");
    c.job_origin = h5::read_string_attribute(file, "job_origin");
    c.dt = h5::read_attribute<double>(file, "dt");
    Handle slips = h5::open_group(file, "slips");
    const auto index = h5::read_vector<std::int64_t>(slips, "index");
    const auto t0 = h5::read_vector<double>(slips, "t_start");
    const auto t1 = h5::read_vector<double>(slips, "t_end");
    const auto size = h5::read_vector<double>(slips, "size");
    for (std::size_t k = 0; k < index.size(); ++k) c.slips.push_back({index[k], t0[k], t1[k], size[k]});
    Handle results = h5::open_group(file, "results");
    std::vector<std::vector<std::int64_t>> ints;
    std::vector<std::vector<double>> doubles;
    std::vector<std::vector<std::int32_t>> int32s;
    ReplicaResult proto;
    for_each_column(
        proto, [&](const char* n, std::int64_t&) { ints.push_back(h5::read_vector<std::int64_t>(results, n)); },
        [&](const char* n, double&) { doubles.push_back(h5::read_vector<double>(results, n)); },
        [&](const char* n, std::int32_t&) { int32s.push_back(h5::read_vector<std::int32_t>(results, n)); });
    const std::size_t rows = ints[0].size();
    for (std::size_t row = 0; row < rows; ++row) {
      ReplicaResult r;
      std::size_t a = 0, b = 0, d = 0;
      for_each_column(
          r, [&](const char*, std::int64_t& v) { v = ints[a++].at(row); }, [&](const char*, double& v) { v = doubles[b++].at(row); },
          [&](const char*, std::int32_t& v) { v = int32s[d++].at(row); });
      c.results.push_back(r);
    }
    Handle failed = h5::open_group(file, "failed");
    const auto fslip = h5::read_vector<std::int64_t>(failed, "slip");
    const auto fstep = h5::read_vector<std::int64_t>(failed, "fork_step");
    const std::string messages = h5::read_string_attribute(failed, "messages");
    std::size_t pos = 0;
    for (std::size_t k = 0; k < fslip.size(); ++k) {
      const auto end = messages.find('\n', pos);
      c.failed.push_back({fslip[k], fstep[k], messages.substr(pos, end - pos)});
      pos = end == std::string::npos ? messages.size() : end + 1;
    }
  } catch (const h5::Error& e) {
    throw InputError(path + ": not slipfork sweep results (" + e.what() + ")");
  } catch (const std::out_of_range&) {
    throw InputError(path + ": damaged results (columns of different lengths)");
  }
  return c;
}

void write_results(const std::string& path, bool exists, const std::string& job_text, const std::string& job_origin,
                   double dt, const std::vector<SlipRecord>& slips, const std::vector<ReplicaResult>& new_results,
                   const std::vector<FailedTask>& failed) {
  h5::write_atomically(path, exists, [&](hid_t file) {
    if (!exists) {
      h5::write_string_attribute(file, "format", kResultsFormat);
      h5::write_attribute<std::int32_t>(file, "format_version", kResultsFormatVersion);
      h5::write_string_attribute(file, "code_version", code_version());
      Handle results = h5::create_group(file, "results");
      ReplicaResult proto;
      for_each_column(
          proto, [&](const char* n, std::int64_t&) { h5::create_extendible<std::int64_t>(results, n); },
          [&](const char* n, double&) { h5::create_extendible<double>(results, n); },
          [&](const char* n, std::int32_t&) { h5::create_extendible<std::int32_t>(results, n); });
    }
    h5::write_string_attribute(file, "job", job_text);
    h5::write_string_attribute(file, "job_origin", job_origin);
    h5::write_attribute(file, "dt", dt);
    write_slips(file, slips);
    write_failed(file, failed);
    if (new_results.empty()) return;
    Handle results = h5::open_group(file, "results");
    std::vector<std::vector<std::int64_t>> ints;
    std::vector<std::vector<double>> doubles;
    std::vector<std::vector<std::int32_t>> int32s;
    std::vector<const char*> int_names, double_names, int32_names;
    ReplicaResult proto;
    for_each_column(
        proto, [&](const char* n, std::int64_t&) { int_names.push_back(n); ints.emplace_back(); },
        [&](const char* n, double&) { double_names.push_back(n); doubles.emplace_back(); },
        [&](const char* n, std::int32_t&) { int32_names.push_back(n); int32s.emplace_back(); });
    for (ReplicaResult r : new_results) {
      std::size_t a = 0, b = 0, d = 0;
      for_each_column(
          r, [&](const char*, std::int64_t& v) { ints[a++].push_back(v); }, [&](const char*, double& v) { doubles[b++].push_back(v); },
          [&](const char*, std::int32_t& v) { int32s[d++].push_back(v); });
    }
    for (std::size_t k = 0; k < ints.size(); ++k) h5::append_vector(results, int_names[k], ints[k]);
    for (std::size_t k = 0; k < doubles.size(); ++k) h5::append_vector(results, double_names[k], doubles[k]);
    for (std::size_t k = 0; k < int32s.size(); ++k) h5::append_vector(results, int32_names[k], int32s[k]);
  });
}

}  // namespace slipfork
