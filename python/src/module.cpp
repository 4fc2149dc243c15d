// The `reglab._reglab` extension: the package's C++ half (reglab/__init__.py
// re-exports it). Errors: reglab::InputError -> reglab.InputError (a ValueError
// with message, fix, file, line, column, key), reglab::RuntimeError ->
// reglab.ReglabError (a RuntimeError); argument mistakes are TypeError / ValueError.
#include <pcl/console/print.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "bindings.hpp"
#include "errors.hpp"

namespace reglab::python {

using namespace pybind11::literals;

namespace {

py::object error_class(const char* name) {
  return py::module_::import("reglab._errors").attr(name);
}

py::object or_none(const std::string& s) { return s.empty() ? py::object(py::none()) : py::object(py::str(s)); }
py::object or_none(int n) { return n > 0 ? py::object(py::int_(n)) : py::object(py::none()); }

void raise_input_error(const InputError& e, const std::string& key) {
  const py::object cls = error_class("InputError");
  const py::object error = cls(e.what(), "message"_a = e.message(), "fix"_a = or_none(e.fix()),
                               "file"_a = or_none(e.where().file), "line"_a = or_none(e.where().line),
                               "column"_a = or_none(e.where().column), "key"_a = or_none(key));
  PyErr_SetObject(cls.ptr(), error.ptr());
}

void set_log_level(const std::string& level) {
  const spdlog::level::level_enum l = level == "debug" ? spdlog::level::debug
                                      : level == "info"  ? spdlog::level::info
                                      : level == "warn"  ? spdlog::level::warn
                                      : level == "error" ? spdlog::level::err
                                      : level == "off"   ? spdlog::level::off
                                                         : spdlog::level::n_levels;
  if (l == spdlog::level::n_levels)
    throw py::value_error("level: '" + level + "' is not one of debug, info, warn, error, off");
  spdlog::set_level(l);
  pcl::console::setVerbosityLevel(l == spdlog::level::debug ? pcl::console::L_DEBUG : pcl::console::L_ALWAYS);
}

}  // namespace

void bind_errors(py::module_& m) {
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const KeyedInputError& e) {
      raise_input_error(e, e.key());
    } catch (const InputError& e) {
      raise_input_error(e, "");
    } catch (const RuntimeError& e) {
      PyErr_SetString(error_class("ReglabError").ptr(), e.what());
    }
  });
  m.def("set_log_level", &set_log_level, "level"_a,
        "How much reglab logs on stderr: 'debug', 'info', 'warn' (the default, as the CLI), 'error' or 'off'.");
}

}  // namespace reglab::python

PYBIND11_MODULE(_reglab, m) {
  using namespace reglab::python;
  m.doc() = "reglab's C++ core: pipelines, registration, reconstruction and studies (use the `reglab` package).";
  m.attr("__version__") = REGLAB_VERSION;
  // the CLI's logging: warnings and errors on stderr, PCL's console quiet
  if (!spdlog::get("reglab")) {
    auto logger = spdlog::stderr_color_mt("reglab");
    spdlog::set_default_logger(logger);
    spdlog::set_pattern("%^[%l]%$ %v");
    spdlog::set_level(spdlog::level::warn);
  }
  pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);
  bind_errors(m);
  bind_clouds(m);
  bind_pipelines(m);
  bind_sequences(m);
  bind_studies(m);
}
