// The Python module `blendedpc` (pybind11) over the public C++ API
// (blendedpc/blendedpc.hpp). Arrays in and out are numpy arrays; the edit runs
// with the GIL released; errors are Python exceptions with the library's messages
// (InputError -> blendedpc.InputError, a ValueError; others -> RuntimeError).
//
// Input arrays (points, rgb, mask, labels): any array-like. points must have
// shape (N, 3) of a real or integer dtype; float64 and integers are converted
// to float32 (as the file readers convert double properties), non-contiguous
// and Fortran-ordered arrays are copied; NaN or inf is a ValueError naming the
// point. rgb must be (N, 3) of an integer dtype in 0..255 (uint8 usually).
// mask and labels are 1-D integer or bool arrays.
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include "blendedpc/blendedpc.hpp"

namespace py = pybind11;
namespace bp = blendedpc;

namespace {

std::string shape_of(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

py::array as_array(const py::object& o, const std::string& what) {
  py::array a;
  try {
    a = py::array::ensure(o);
  } catch (const py::error_already_set&) {
  }
  if (!a) throw bp::InputError(what, "expected a numpy array (or a nested sequence of numbers)");
  const char kind = a.dtype().kind();
  if (kind != 'f' && kind != 'i' && kind != 'u' && kind != 'b')
    throw bp::InputError(what, std::string("expected numbers, got dtype '") + std::string(py::str(a.dtype())) + "'");
  return a;
}

// (N, 3) float32 values, row-major (a copy: the caller's array is never kept).
std::vector<float> points_of(const py::object& o, const std::string& what) {
  py::array a = as_array(o, what);
  if (a.ndim() != 2 || a.shape(1) != 3)
    throw bp::InputError(what, "expected an array of shape (N, 3), got shape " + shape_of(a));
  auto f = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(a);
  if (!f) throw bp::InputError(what, "cannot be converted to float32");
  return std::vector<float>(f.data(), f.data() + f.size());
}

// (N, 3) integers in 0..255 -> 0..1 floats as the PLY reader scales uchar colours.
std::vector<float> rgb_of(const py::object& o, size_t n) {
  py::array a = as_array(o, "rgb");
  if (a.ndim() != 2 || a.shape(1) != 3 || size_t(a.shape(0)) != n)
    throw bp::InputError("rgb", "expected an array of shape (" + std::to_string(n) + ", 3), got shape " + shape_of(a));
  const char kind = a.dtype().kind();
  if (kind != 'u' && kind != 'i')
    throw bp::InputError("rgb", std::string("expected integer colours 0..255 (uint8), got dtype '") +
                                    std::string(py::str(a.dtype())) + "'");
  auto v = py::array_t<int64_t, py::array::c_style | py::array::forcecast>::ensure(a);
  std::vector<float> rgb(size_t(v.size()));
  for (py::ssize_t i = 0; i < v.size(); ++i) {
    const int64_t c = v.data()[i];
    if (c < 0 || c > 255) throw bp::InputError("rgb", "value " + std::to_string(c) + " is outside 0..255");
    rgb[size_t(i)] = float(double(c) * (1.0 / 255.0));
  }
  return rgb;
}

std::vector<int32_t> ints_of(const py::object& o, const std::string& what) {
  py::array a = as_array(o, what);
  if (a.ndim() != 1) throw bp::InputError(what, "expected a 1-D array, got shape " + shape_of(a));
  if (a.dtype().kind() == 'f') throw bp::InputError(what, "expected integers (or bools), got dtype '" +
                                                              std::string(py::str(a.dtype())) + "'");
  auto v = py::array_t<int64_t, py::array::c_style | py::array::forcecast>::ensure(a);
  std::vector<int32_t> out(size_t(v.size()));
  for (py::ssize_t i = 0; i < v.size(); ++i) {
    const int64_t x = v.data()[i];
    if (x < INT32_MIN || x > INT32_MAX) throw bp::InputError(what, "value " + std::to_string(x) + " is out of range");
    out[size_t(i)] = int32_t(x);
  }
  return out;
}

bp::Cloud cloud_of(const py::object& points, const py::object& rgb, const std::string& what = "points") {
  bp::Cloud c;
  c.points = points_of(points, what);
  if (!rgb.is_none()) c.rgb = rgb_of(rgb, c.points.size() / 3);
  return c;
}

py::array_t<float> xyz_array(const std::vector<float>& v) {
  py::array_t<float> a({py::ssize_t(v.size() / 3), py::ssize_t(3)});
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}

// 0..1 colours -> uint8 as the PLY writer stores them: round(clamp(c, 0, 1) * 255).
py::object rgb_array(const std::vector<float>& v) {
  if (v.empty()) return py::none();
  py::array_t<uint8_t> a({py::ssize_t(v.size() / 3), py::ssize_t(3)});
  uint8_t* d = a.mutable_data();
  for (size_t i = 0; i < v.size(); ++i) d[i] = uint8_t(std::round(std::fmin(std::fmax(v[i], 0.0f), 1.0f) * 255.0f));
  return a;
}

template <typename T, typename U>
py::array_t<T> vec_array(const std::vector<U>& v) {
  py::array_t<T> a(py::ssize_t(v.size()));
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}

bp::Frame frame_of(const std::string& f) {
  if (f == "y" || f == "y_up") return bp::Frame::y_up;
  if (f == "z" || f == "z_up") return bp::Frame::z_up;
  if (f == "shapetalk") return bp::Frame::shapetalk;
  throw bp::InputError("frame", "expected 'y', 'z' or 'shapetalk', got '" + f + "'");
}

bp::Mode mode_of(const std::string& m) {
  if (m == "blend") return bp::Mode::blend;
  if (m == "inpaint-only" || m == "inpaint_only") return bp::Mode::inpaint_only;
  if (m == "repaint") return bp::Mode::repaint;
  throw bp::InputError("mode", "expected blend, inpaint-only or repaint, got '" + m + "'");
}

// "leg" / "leg,arm" (the CLI's --part) / ["leg", "arm"].
std::vector<std::string> parts_of(const py::object& o) {
  std::vector<std::string> v;
  if (o.is_none()) return v;
  if (py::isinstance<py::str>(o)) {
    std::string cur;
    for (char c : o.cast<std::string>() + ",") {
      if (c == ',') {
        while (!cur.empty() && cur.back() == ' ') cur.pop_back();
        const size_t b = cur.find_first_not_of(' ');
        if (b != std::string::npos) v.push_back(cur.substr(b));
        cur.clear();
      } else {
        cur += c;
      }
    }
    return v;
  }
  for (auto item : o) v.push_back(py::cast<std::string>(item));
  return v;
}

// Progress to a Python callable (step, total), with the GIL; Ctrl-C (a pending
// signal) stops the edit with KeyboardInterrupt.
bp::RunOptions run_options(const py::object& progress) {
  bp::RunOptions run;
  py::object cb = progress;  // held by the lambda; released with the GIL held (see edit())
  run.progress = [cb](const bp::Progress& p) {
    py::gil_scoped_acquire gil;
    if (PyErr_CheckSignals() != 0) throw py::error_already_set();
    if (!cb.is_none()) cb(p.step, p.total);
  };
  return run;
}

struct Result {
  py::object points, rgb, base, base_rgb, copy, copy_rgb, sampled, mask, sample_indices, metadata;
  std::string category, category_rule, part_source, upsample_note;
  std::vector<std::string> parts;
  bool upsampled = false;
  double seconds = 0;
};

Result to_python(const bp::EditResult& r) {
  Result o;
  o.points = xyz_array(r.output.points);
  o.rgb = rgb_array(r.output.rgb);
  o.base = xyz_array(r.base.points);
  o.base_rgb = rgb_array(r.base.rgb);
  if (r.copy.size()) {
    o.copy = xyz_array(r.copy.points);
    o.copy_rgb = rgb_array(r.copy.rgb);
  } else {
    o.copy = o.copy_rgb = py::none();
  }
  o.sampled = xyz_array(r.sampled.points);
  o.mask = vec_array<bool>(r.mask);
  o.sample_indices = vec_array<int32_t>(r.sample_indices);
  o.metadata = py::module_::import("json").attr("loads")(r.metadata_json);
  o.category = r.category;
  o.category_rule = r.category_rule;
  o.part_source = r.part_source;
  o.upsample_note = r.upsample_note;
  o.parts = r.parts;
  o.upsampled = r.upsampled;
  o.seconds = r.seconds;
  return o;
}

struct EditArgs {
  bp::EditRequest req;
  bp::RunOptions run;
};

EditArgs edit_args(const std::string& prompt, const std::optional<std::string>& category, const py::object& part,
                   const py::object& mask, const py::object& labels, int t_r, uint64_t seed, int steps,
                   double guidance, bool upsample, int upsample_steps, const std::string& mode,
                   const std::string& frame, bool postprocess, const std::string& copy_prompt,
                   const py::object& progress) {
  EditArgs a;
  bp::EditRequest& q = a.req;
  q.prompt = prompt;
  q.category = category.value_or("");
  q.parts = parts_of(part);
  if (!mask.is_none()) q.mask = ints_of(mask, "mask");
  if (!labels.is_none()) q.labels = ints_of(labels, "labels");
  if (!q.mask.empty() && !q.labels.empty()) throw bp::InputError("mask", "give mask or labels, not both");
  q.t_r = t_r;
  q.seed = seed;
  q.steps = steps;
  q.guidance = guidance;
  q.upsample = upsample;
  q.upsample_steps = upsample_steps;
  q.mode = mode_of(mode);
  q.frame = frame_of(frame);
  q.postprocess = postprocess;
  q.copy_prompt = copy_prompt;
  if (!progress.is_none() && !PyCallable_Check(progress.ptr()))
    throw bp::InputError("progress", "expected a callable progress(step, total) or None");
  a.run = run_options(progress);
  return a;
}

// Runs f with the GIL released; the callable the RunOptions hold is dropped
// with the GIL held.
template <typename F>
auto without_gil(EditArgs& a, F&& f) {
  std::optional<decltype(f())> out;
  {
    py::gil_scoped_release nogil;
    try {
      out.emplace(f());
    } catch (...) {
      py::gil_scoped_acquire gil;
      a.run = {};
      throw;
    }
  }
  a.run = {};
  return std::move(*out);
}

#define BPC_EDIT_ARGS                                                                                              \
  py::arg("prompt"), py::kw_only(), py::arg("category") = py::none(), py::arg("part") = py::none(),              \
      py::arg("mask") = py::none(), py::arg("labels") = py::none(), py::arg("t_r") = 20, py::arg("seed") = 0,    \
      py::arg("steps") = 64, py::arg("guidance") = 3.0, py::arg("upsample") = true,                              \
      py::arg("upsample_steps") = 64, py::arg("mode") = "blend", py::arg("frame") = "y",                         \
      py::arg("postprocess") = false, py::arg("copy_prompt") = "COPY", py::arg("progress") = py::none()

}  // namespace

PYBIND11_MODULE(blendedpc, m) {
  m.doc() =
      "blendedpc: text-guided localized point-cloud editing (BlendedPC on Point-E).\n\n"
      "    s = blendedpc.Session('models/')\n"
      "    r = s.edit(points, 'shorter legs', category='chair')   # points: (N, 3) array\n"
      "    r.points, r.rgb, r.copy, r.mask, r.metadata\n";
  m.attr("__version__") = bp::version();

  // Most derived last: pybind11 tries the translators newest first.
  static py::exception<bp::Error> error(m, "Error", PyExc_RuntimeError);
  static py::exception<bp::InputError> input_error(m, "InputError", PyExc_ValueError);
  static py::exception<bp::Cancelled> cancelled(m, "Cancelled", error.ptr());
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const bp::Cancelled& e) {
      PyErr_SetString(cancelled.ptr(), e.what());
    } catch (const bp::InputError& e) {
      PyErr_SetString(input_error.ptr(), e.what());
    } catch (const bp::Error& e) {
      PyErr_SetString(error.ptr(), e.what());
    }
  });
  error.doc() = "A runtime failure (the CLI's exit 1); a RuntimeError.";
  input_error.doc() = "Bad input or options (the CLI's exit 2), with the CLI's message; a ValueError.";
  cancelled.doc() = "The call was stopped by Session.cancel().";

  m.def("version", &bp::version, "The library version.");
  m.def("default_models_dir", [] { return bp::default_models_dir(); },
        "The models folder used when none is given ($BLENDEDPC_MODELS, the user's, the installed one).");
  m.def("set_threads", &bp::set_threads, py::arg("n"),
        "Worker threads for every session (0 = all cores). Results do not depend on it.");
  m.def("set_precision", &bp::set_precision, py::arg("precision"),
        "Transformer products for every session: 'fp32' (default) or 'bf16'.");

  m.def(
      "read_cloud",
      [](const std::filesystem::path& path, int obj_samples, uint64_t seed) {
        bp::Cloud c = bp::read_cloud(path, obj_samples, seed);
        return py::make_tuple(xyz_array(c.points), rgb_array(c.rgb),
                              c.labels.empty() ? py::object(py::none()) : py::object(vec_array<int32_t>(c.labels)));
      },
      py::arg("path"), py::arg("obj_samples") = 16384, py::arg("seed") = 0,
      "Reads a point cloud (.ply .pcd .xyz .txt .pts .npy .npz .obj): (points float32 (N, 3), rgb uint8 (N, 3) or "
      "None, labels int32 (N,) or None).");
  m.def(
      "write_cloud",
      [](const std::filesystem::path& path, const py::object& points, const py::object& rgb, const py::object& labels,
         bool ascii) {
        bp::Cloud c = cloud_of(points, rgb);
        if (!labels.is_none()) c.labels = ints_of(labels, "labels");
        bp::write_cloud(path, c, ascii);
      },
      py::arg("path"), py::arg("points"), py::arg("rgb") = py::none(), py::arg("labels") = py::none(),
      py::arg("ascii") = false, "Writes a point cloud (.ply binary unless ascii, .npz, .npy), as blendedpc edit does.");

  py::class_<Result>(m, "Result", "The outcome of Session.edit. Clouds are in the input's frame and scale.")
      .def_readonly("points", &Result::points, "Edited points, float32 (M, 3): the N base points, then the upsampler's")
      .def_readonly("rgb", &Result::rgb, "Their colours, uint8 (M, 3) (what output.ply stores)")
      .def_readonly("base", &Result::base, "The edited base stage, float32 (N, 3)")
      .def_readonly("base_rgb", &Result::base_rgb, "Its colours, uint8 (N, 3)")
      .def_readonly("copy", &Result::copy, "The copy (reconstruction) pass, float32 (N, 3); None for inpaint-only")
      .def_readonly("copy_rgb", &Result::copy_rgb, "Its colours, uint8 (N, 3)")
      .def_readonly("sampled", &Result::sampled, "The N input points the models saw, float32 (N, 3)")
      .def_readonly("mask", &Result::mask, "bool (N,): True where a base point (the first N of points) was edited")
      .def_readonly("sample_indices", &Result::sample_indices, "int32 (N,): each base point's index in the input")
      .def_readonly("metadata", &Result::metadata, "dict: what metadata.json records (prompt, options, models, seconds)")
      .def_readonly("category", &Result::category)
      .def_readonly("category_rule", &Result::category_rule)
      .def_readonly("parts", &Result::parts)
      .def_readonly("part_source", &Result::part_source)
      .def_readonly("upsampled", &Result::upsampled)
      .def_readonly("upsample_note", &Result::upsample_note)
      .def_readonly("seconds", &Result::seconds)
      .def("__repr__", [](const Result& r) {
        std::string parts;
        for (auto& p : r.parts) parts += (parts.empty() ? "" : ",") + p;
        return "<blendedpc.Result " + r.category + " part " + parts + ", " +
               std::to_string(py::len(r.points)) + " points>";
      });

  py::class_<bp::Session>(m, "Session",
                          "The models of a models folder, loaded on first use and kept; one thread at a time.")
      .def(py::init([](const std::optional<std::filesystem::path>& dir, bool require_upsampler) {
             bp::SessionOptions o;
             o.models_dir = dir.value_or("");
             o.require_upsampler = require_upsampler;
             return std::make_unique<bp::Session>(o);
           }),
           py::arg("models_dir") = py::none(), py::arg("require_upsampler") = false,
           "models_dir: None = blendedpc.default_models_dir().")
      .def_property_readonly("models_dir", [](const bp::Session& s) { return s.models_dir(); })
      .def_property_readonly("has_upsampler", &bp::Session::has_upsampler)
      .def(
          "edit",
          [](bp::Session& s, const py::object& points, const std::string& prompt,
             const std::optional<std::string>& category, const py::object& part, const py::object& mask,
             const py::object& labels, int t_r, uint64_t seed, int steps, double guidance, bool upsample,
             int upsample_steps, const std::string& mode, const std::string& frame, bool postprocess,
             const std::string& copy_prompt, const py::object& progress, const py::object& rgb) {
            bp::Cloud in = cloud_of(points, rgb);
            EditArgs a = edit_args(prompt, category, part, mask, labels, t_r, seed, steps, guidance, upsample,
                                   upsample_steps, mode, frame, postprocess, copy_prompt, progress);
            bp::EditResult r = without_gil(a, [&] { return s.edit(in, a.req, a.run); });
            return to_python(r);
          },
          py::arg("points"), BPC_EDIT_ARGS, py::arg("rgb") = py::none(),
          "Edits a cloud: points (N, 3) (float32; float64 and integers are converted, non-contiguous arrays "
          "copied), optional rgb uint8 (N, 3). part: 'leg', 'leg,arm' or a list; mask/labels: per input or sampled "
          "point. progress(step, total) is called after every diffusion step of each stage (each stage counts "
          "from 0 to its own total). The GIL is released while the models run.")
      .def(
          "edit_file",
          [](bp::Session& s, const std::filesystem::path& path, const std::string& prompt,
             const std::optional<std::string>& category, const py::object& part, const py::object& mask,
             const py::object& labels, int t_r, uint64_t seed, int steps, double guidance, bool upsample,
             int upsample_steps, const std::string& mode, const std::string& frame, bool postprocess,
             const std::string& copy_prompt, const py::object& progress) {
            EditArgs a = edit_args(prompt, category, part, mask, labels, t_r, seed, steps, guidance, upsample,
                                   upsample_steps, mode, frame, postprocess, copy_prompt, progress);
            bp::EditResult r = without_gil(a, [&] { return s.edit_file(path, a.req, a.run); });
            return to_python(r);
          },
          py::arg("path"), BPC_EDIT_ARGS,
          "Edits a file as `blendedpc edit --in` does (ShapeTalk .npz frame, category from the path, chained edits).")
      .def(
          "segment",
          [](bp::Session& s, const py::object& points, const std::string& category, const std::string& frame,
             uint64_t seed) {
            bp::Cloud c = cloud_of(points, py::none());
            const bp::Frame f = frame_of(frame);
            std::vector<int32_t> labels;
            {
              py::gil_scoped_release nogil;
              labels = s.segment(c, category, f, seed);
            }
            return vec_array<int32_t>(labels);
          },
          py::arg("points"), py::arg("category"), py::arg("frame") = "y", py::arg("seed") = 0,
          "Part labels int32 (N,) from the category's PointNet (as blendedpc segment); names: part_names(category).")
      .def_static("part_names", &bp::Session::part_names, py::arg("category"),
                  "The part names of a category in label order.")
      .def(
          "mesh",
          [](bp::Session& s, const py::object& points, const py::object& rgb, const std::string& frame, int grid,
             const py::object& progress) {
            bp::Cloud c = cloud_of(points, rgb);
            EditArgs a;
            if (!progress.is_none() && !PyCallable_Check(progress.ptr()))
              throw bp::InputError("progress", "expected a callable progress(step, total) or None");
            a.run = run_options(progress);
            const bp::Frame f = frame_of(frame);
            bp::Mesh mesh = without_gil(a, [&] { return s.mesh(c, f, grid, a.run); });
            py::array_t<int32_t> faces({py::ssize_t(mesh.faces.size() / 3), py::ssize_t(3)});
            std::copy(mesh.faces.begin(), mesh.faces.end(), faces.mutable_data());
            return py::make_tuple(xyz_array(mesh.vertices), faces, rgb_array(mesh.rgb));
          },
          py::arg("points"), py::arg("rgb") = py::none(), py::arg("frame") = "y", py::arg("grid") = 128,
          py::arg("progress") = py::none(),
          "Meshes a cloud with Point-E's SDF model: (vertices float32 (V, 3), faces int32 (F, 3), rgb uint8 or None).")
      .def(
          "generate",
          [](bp::Session& s, const std::string& prompt, uint64_t seed, double guidance, int steps, bool upsample,
             int upsample_steps, const py::object& progress) {
            EditArgs a;
            if (!progress.is_none() && !PyCallable_Check(progress.ptr()))
              throw bp::InputError("progress", "expected a callable progress(step, total) or None");
            a.run = run_options(progress);
            bp::GenerateRequest g{prompt, seed, guidance, steps, upsample, upsample_steps};
            bp::Cloud c = without_gil(a, [&] { return s.generate(g, a.run); });
            return py::make_tuple(xyz_array(c.points), rgb_array(c.rgb));
          },
          py::arg("prompt"), py::kw_only(), py::arg("seed") = 0, py::arg("guidance") = 3.0, py::arg("steps") = 64,
          py::arg("upsample") = true, py::arg("upsample_steps") = 64, py::arg("progress") = py::none(),
          "Point-E text -> cloud, as blendedpc generate: (points float32 (M, 3), Y up; rgb uint8 (M, 3)).")
      .def("cancel", &bp::Session::cancel,
           "Stops the calls running on this session at their next step (blendedpc.Cancelled). Any thread.");

  m.def(
      "chamfer",
      [](const py::object& a, const py::object& b) {
        return bp::chamfer(points_of(a, "a"), points_of(b, "b"));
      },
      py::arg("a"), py::arg("b"), "ChangeIt3D's Chamfer distance of two (N, 3) clouds as given (float32).");
  m.def(
      "gd",
      [](const py::object& source, const py::object& edited, int points, uint64_t seed) {
        return bp::gd(points_of(source, "source"), points_of(edited, "edited"), bp::MetricOptions{points, seed});
      },
      py::arg("source"), py::arg("edited"), py::arg("points") = 2048, py::arg("seed") = 0,
      "GD: Chamfer x 1000 after FPS to `points` (0 = all), as blendedpc metrics' gd.x1000.");
  m.def(
      "lgd",
      [](const py::object& source, const py::object& edited, const py::object& mask, int points, uint64_t seed) {
        auto m = ints_of(mask, "mask");
        return bp::lgd(points_of(source, "source"), points_of(edited, "edited"), m, bp::MetricOptions{points, seed});
      },
      py::arg("source"), py::arg("edited"), py::arg("mask"), py::arg("points") = 2048, py::arg("seed") = 0,
      "The paper's l-GD x 1000: Chamfer outside the edited part; mask 0/1 per source point (1 = edited), "
      "as blendedpc metrics --mask.");
}
