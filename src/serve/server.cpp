#include "blendedpc/core/strings.hpp"
#include "blendedpc/serve/server.hpp"

#include <httplib.h>
#include <unistd.h>

#include <charconv>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "blendedpc/core/error.hpp"
#include "blendedpc/core/fileutil.hpp"
#include "blendedpc/render/viewer.hpp"
#include "blendedpc/segment/parts.hpp"
#include "embed/serve_app.hpp"

namespace bpc::serve {

namespace fs = std::filesystem;
using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

namespace {

const char* kExtensions[] = {".ply", ".pcd", ".obj", ".npz", ".npy", ".xyz", ".txt", ".pts"};


bool known_extension(const std::string& ext) {
  for (const char* e : kExtensions)
    if (ext == e) return true;
  return false;
}

// A file name reduced to [A-Za-z0-9._-] (no folders), keeping its extension.
std::string safe_name(const std::string& given) {
  std::string base = fs::path(given).filename().string(), out;
  for (char c : base) out += (std::isalnum((unsigned char)c) || c == '.' || c == '-' || c == '_') ? c : '_';
  while (!out.empty() && out[0] == '.') out.erase(0, 1);
  return out.empty() ? "shape" : out;
}

void reply(httplib::Response& res, int status, const json& body) {
  res.status = status;
  res.set_content(body.dump(), "application/json");
}
void fail(httplib::Response& res, int status, const std::string& msg) {
  reply(res, status, json{{"error", "blendedpc: error: " + msg}});
}

// A form field from a multipart body or the query / url-encoded body.
std::string field(const httplib::Request& req, const std::string& key) {
  if (req.has_file(key)) return req.get_file_value(key).content;
  if (req.has_param(key)) return req.get_param_value(key);
  return "";
}

template <class T>
bool parse_number(const std::string& s, T* out) {
  if (s.empty()) return false;
  auto r = std::from_chars(s.data(), s.data() + s.size(), *out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

struct Shape {
  std::string id;
  ShapeInfo info;
  std::string view_html;  // built on first request
};

enum class JobState { queued, running, done, failed, cancelled };
const char* state_name(JobState s) {
  switch (s) {
    case JobState::queued: return "queued";
    case JobState::running: return "running";
    case JobState::done: return "done";
    case JobState::failed: return "failed";
    case JobState::cancelled: return "cancelled";
  }
  return "?";
}

struct Job {
  std::string id, shape_id;
  EditJob request;
  JobState state = JobState::queued;
  std::string stage, error, part;
  int step = 0, total = 0;
  Clock::time_point queued_at = Clock::now(), started_at, stage_started_at;
  double seconds = 0;
  std::vector<std::string> files;
  fs::path out;
  std::atomic<bool> cancel{false};
  std::string view_html;
};

}  // namespace

struct Server::Impl {
  ServerOptions opt;
  std::unique_ptr<EditBackend> backend;
  httplib::Server http;
  fs::path work;
  bool own_work = false;
  int bound_port = -1;

  std::mutex mu;  // guards everything below
  std::condition_variable cv;
  std::map<std::string, std::shared_ptr<Shape>> shapes;
  std::map<std::string, std::shared_ptr<Job>> jobs;
  std::deque<std::shared_ptr<Job>> queue;
  std::shared_ptr<Job> running;
  std::map<std::string, int> next_id;  // per prefix: s1, s2, ... and j1, j2, ...
  bool stopping = false;
  std::thread worker;

  void log(const std::string& s) {
    if (!opt.quiet) std::fprintf(stderr, "serve: %s\n", s.c_str());
  }

  std::string new_id(const std::string& prefix) { return prefix + std::to_string(++next_id[prefix]); }

  std::shared_ptr<Shape> find_shape(const std::string& id) {
    std::lock_guard<std::mutex> l(mu);
    auto it = shapes.find(id);
    return it == shapes.end() ? nullptr : it->second;
  }
  std::shared_ptr<Job> find_job(const std::string& id) {
    std::lock_guard<std::mutex> l(mu);
    auto it = jobs.find(id);
    return it == jobs.end() ? nullptr : it->second;
  }

  json shape_json(const Shape& s) {
    json parts = json::array();
    std::vector<int> counts(s.info.part_names.size(), 0);
    for (int32_t l : s.info.labels)
      if (l >= 0 && size_t(l) < counts.size()) ++counts[size_t(l)];
    for (size_t i = 0; i < counts.size(); ++i) parts.push_back({{"name", s.info.part_names[i]}, {"label", i}, {"points", counts[i]}});
    return {{"id", s.id},         {"name", s.info.name},
            {"category", s.info.category}, {"up", s.info.up},
            {"seed", s.info.seed}, {"source_points", s.info.source_points},
            {"points", s.info.model_points.size()}, {"parts", parts},
            {"view", "/api/shape/" + s.id + "/view.html#show=parts"}};
  }

  json job_json(const Job& j) {
    json r = {{"id", j.id},       {"shape", j.shape_id},   {"state", state_name(j.state)},
              {"prompt", j.request.prompt}, {"part", j.part}, {"stage", j.stage},
              {"step", j.step},   {"total", j.total},      {"error", j.error}};
    const auto now = Clock::now();
    if (j.state == JobState::running) {
      r["elapsed"] = std::chrono::duration<double>(now - j.started_at).count();
      if (j.step > 0 && j.total > 0) {
        const double per = std::chrono::duration<double>(now - j.stage_started_at).count() / j.step;
        r["eta"] = per * (j.total - j.step);  // this stage's
      }
    } else if (j.state == JobState::queued) {
      int ahead = running ? 1 : 0;
      for (auto& q : queue) {
        if (q.get() == &j) break;
        ++ahead;
      }
      r["ahead"] = ahead;
    } else {
      r["seconds"] = j.seconds;
    }
    if (j.state == JobState::done) {
      r["view"] = "/api/job/" + j.id + "/view.html";
      json files = json::array();
      for (auto& f : j.files) files.push_back({{"name", f}, {"url", "/api/job/" + j.id + "/file/" + f}});
      r["files"] = files;
    }
    return r;
  }

  // A shape from a file already written under work/shapes/<id>/.
  std::shared_ptr<Shape> add_shape(const std::string& id, const fs::path& file, const std::string& name,
                                   const std::string& category, const std::string& up, uint64_t seed) {
    auto s = std::make_shared<Shape>();
    s->id = id;
    s->info = backend->load_shape(file, name, category, up, seed);
    std::lock_guard<std::mutex> l(mu);
    shapes[id] = s;
    return s;
  }

  void on_shape(const httplib::Request& req, httplib::Response& res) {
    const std::string category = field(req, "category"), up = field(req, "up").empty() ? "y" : field(req, "up");
    uint64_t seed = 0;
    if (!field(req, "seed").empty() && !parse_number(field(req, "seed"), &seed))
      return fail(res, 400, "seed: '" + field(req, "seed") + "' is not a non-negative integer");
    std::string name, pick = field(req, "pick");
    std::string id;
    {
      std::lock_guard<std::mutex> l(mu);
      id = new_id("s");
    }
    const fs::path dir = work / "shapes" / id;
    try {
      fs::path file;
      if (req.has_file("file") && !req.get_file_value("file").filename.empty()) {
        const auto& f = req.get_file_value("file");
        name = safe_name(f.filename);
        const std::string ext = to_lower(fs::path(name).extension().string());
        if (!known_extension(ext))
          return fail(res, 400, f.filename + ": expected a shape file (.ply .pcd .obj .npz .npy .xyz .txt .pts)");
        if (f.content.size() > opt.max_upload_bytes)
          return fail(res, 413, f.filename + ": " + std::to_string(f.content.size()) + " bytes is over the upload limit of " +
                                    std::to_string(opt.max_upload_bytes) + " bytes");
        if (f.content.empty()) return fail(res, 400, f.filename + ": the file is empty");
        fs::create_directories(dir);
        file = dir / name;
        write_file_atomically(file, f.content.data(), f.content.size());
      } else if (!pick.empty()) {
        if (opt.shapes_dir.empty()) return fail(res, 400, "pick: this server offers no shapes (--shapes DIR)");
        name = safe_name(pick);
        if (name != pick || !fs::is_regular_file(opt.shapes_dir / name))
          return fail(res, 404, "pick: no shape named '" + pick + "'");
        fs::create_directories(dir);
        file = dir / name;
        fs::copy_file(opt.shapes_dir / name, file);
      } else {
        return fail(res, 400, "no shape: upload a file or pick one");
      }
      auto s = add_shape(id, file, name, category, up, seed);
      log("shape " + id + ": " + name + " (" + s->info.category + ", " + std::to_string(s->info.source_points) + " points)");
      reply(res, 200, shape_json(*s));
    } catch (const InputError& e) {
      std::error_code ec;
      fs::remove_all(dir, ec);
      log("shape rejected: " + std::string(e.what()));
      fail(res, 400, e.what());
    }
  }

  void on_shape_view(const httplib::Request& req, httplib::Response& res) {
    auto s = find_shape(req.matches[1]);
    if (!s) return fail(res, 404, "no shape " + std::string(req.matches[1]));
    std::lock_guard<std::mutex> l(mu);
    if (s->view_html.empty()) {
      render::EditView v;
      v.name = s->info.name;
      v.up = s->info.up;
      v.input = s->info.model_points;
      v.output = s->info.model_points;
      v.part_labels = s->info.labels;
      v.part_names = s->info.part_names;
      v.metadata_json = json{{"prompt", s->info.name}, {"category", s->info.category}, {"points", s->info.model_points.size()},
                             {"seed", s->info.seed}}.dump();
      render::ViewerOptions vo;
      vo.title = s->info.name + " (" + s->info.category + ")";
      s->view_html = render::viewer_html({v}, vo);
    }
    res.set_content(s->view_html, "text/html");
  }

  void on_part(const httplib::Request& req, httplib::Response& res) {
    auto s = find_shape(field(req, "shape"));
    if (!s) return fail(res, 404, "no shape '" + field(req, "shape") + "' (upload one first)");
    const PartFound f = backend->find_part(s->info, field(req, "prompt"), field(req, "part"));
    reply(res, 200, {{"part", f.part}, {"how", f.how}, {"points", f.points}, {"of", s->info.model_points.size()},
                     {"error", f.error}});
  }

  void on_edit(const httplib::Request& req, httplib::Response& res) {
    auto s = find_shape(field(req, "shape"));
    if (!s) return fail(res, 404, "no shape '" + field(req, "shape") + "' (upload one first)");
    EditJob e;
    e.prompt = field(req, "prompt");
    e.part = field(req, "part");
    e.profile = field(req, "profile").empty() ? "full" : field(req, "profile");
    if (e.prompt.empty()) return fail(res, 400, "prompt: an edit prompt is required (e.g. \"shorter legs\")");
    if (e.prompt.size() > 1000) return fail(res, 400, "prompt: longer than 1000 characters");
    if (e.profile != "full" && e.profile != "fast") return fail(res, 400, "profile: expected full or fast");
    if (!field(req, "t_r").empty() && (!parse_number(field(req, "t_r"), &e.t_r) || e.t_r < 1))
      return fail(res, 400, "t_r: '" + field(req, "t_r") + "' is not a positive integer");
    for (auto [key, dst] : {std::pair<const char*, int*>{"steps", &e.steps}, {"upsample_steps", &e.upsample_steps}})
      if (!field(req, key).empty() && (!parse_number(field(req, key), dst) || *dst < 1 || *dst > 1024))
        return fail(res, 400, std::string(key) + ": '" + field(req, key) + "' is not within 1..1024");
    e.seed = s->info.seed;
    if (!field(req, "seed").empty() && !parse_number(field(req, "seed"), &e.seed))
      return fail(res, 400, "seed: '" + field(req, "seed") + "' is not a non-negative integer");
    const PartFound f = backend->find_part(s->info, e.prompt, e.part);
    if (f.part.empty() || f.points == 0) return fail(res, 400, f.error);
    if (e.seed != s->info.seed) {  // the model points depend on the seed: the shape sampled again
      std::string id;
      {
        std::lock_guard<std::mutex> l(mu);
        id = new_id("s");
      }
      try {
        s = add_shape(id, s->info.file, s->info.name, s->info.category, s->info.up, e.seed);
      } catch (const InputError& ex) {
        return fail(res, 400, ex.what());
      }
    }
    std::lock_guard<std::mutex> l(mu);
    if (stopping) return fail(res, 503, "the server is stopping");
    if (int(queue.size()) >= opt.max_queue)
      return fail(res, 503, "the queue is full (" + std::to_string(opt.max_queue) + " edits waiting); try again later");
    auto j = std::make_shared<Job>();
    j->id = new_id("j");
    j->shape_id = s->id;
    j->request = e;
    j->part = f.part;
    j->out = work / "jobs" / j->id / "out";
    jobs[j->id] = j;
    queue.push_back(j);
    cv.notify_all();
    log("edit " + j->id + " queued: '" + e.prompt + "' on " + s->id);
    reply(res, 200, job_json(*j));
  }

  void on_job(const httplib::Request& req, httplib::Response& res) {
    auto j = find_job(req.matches[1]);
    if (!j) return fail(res, 404, "no edit " + std::string(req.matches[1]));
    std::lock_guard<std::mutex> l(mu);
    reply(res, 200, job_json(*j));
  }

  void on_cancel(const httplib::Request& req, httplib::Response& res) {
    auto j = find_job(req.matches[1]);
    if (!j) return fail(res, 404, "no edit " + std::string(req.matches[1]));
    std::lock_guard<std::mutex> l(mu);
    if (j->state == JobState::queued) {
      for (auto it = queue.begin(); it != queue.end(); ++it)
        if (*it == j) {
          queue.erase(it);
          break;
        }
      j->state = JobState::cancelled;
    } else if (j->state == JobState::running) {
      j->cancel = true;  // the worker stops at the next step
    }
    reply(res, 200, job_json(*j));
  }

  void on_job_view(const httplib::Request& req, httplib::Response& res) {
    auto j = find_job(req.matches[1]);
    if (!j) return fail(res, 404, "no edit " + std::string(req.matches[1]));
    std::unique_lock<std::mutex> l(mu);
    if (j->state != JobState::done) return fail(res, 409, "edit " + j->id + " is " + state_name(j->state));
    if (j->view_html.empty()) {
      render::ViewerOptions vo;
      vo.title = j->request.prompt;
      render::EditView v = render::load_edit_folder(j->out);
      v.name = j->request.prompt;
      j->view_html = render::viewer_html({v}, vo);
    }
    res.set_content(j->view_html, "text/html");
  }

  void on_file(const httplib::Request& req, httplib::Response& res) {
    auto j = find_job(req.matches[1]);
    if (!j) return fail(res, 404, "no edit " + std::string(req.matches[1]));
    const std::string name = req.matches[2];
    std::vector<std::string> files;
    {
      std::lock_guard<std::mutex> l(mu);
      if (j->state != JobState::done) return fail(res, 409, "edit " + j->id + " is " + state_name(j->state));
      files = j->files;
    }
    if (std::find(files.begin(), files.end(), name) == files.end()) return fail(res, 404, "no file '" + name + "'");
    std::string bytes = read_file_text(j->out / name);
    res.set_header("Content-Disposition", "attachment; filename=\"" + name + "\"");
    const std::string ext = fs::path(name).extension().string();
    res.set_content(std::move(bytes), ext == ".json" ? "application/json" : ext == ".png" ? "image/png" : "application/octet-stream");
  }

  void on_info(const httplib::Request&, httplib::Response& res) {
    json cats = json::array();
    for (const auto& c : segment::all_categories())
      if (c.has_segmenter) cats.push_back({{"name", c.name}, {"parts", c.parts}});
    json picks = json::array();
    if (!opt.shapes_dir.empty() && fs::is_directory(opt.shapes_dir)) {
      std::vector<std::string> names;
      for (const auto& e : fs::directory_iterator(opt.shapes_dir))
        if (e.is_regular_file() && known_extension(to_lower(e.path().extension().string())) &&
            safe_name(e.path().filename().string()) == e.path().filename().string())
          names.push_back(e.path().filename().string());
      std::sort(names.begin(), names.end());
      for (auto& n : names) picks.push_back(n);
    }
    reply(res, 200, {{"backend", backend->description()}, {"categories", cats}, {"t_r", backend->default_t_r()},
                     {"picks", picks}, {"max_upload_bytes", opt.max_upload_bytes}});
  }

  void work_loop() {
    for (;;) {
      std::shared_ptr<Job> j;
      std::shared_ptr<Shape> s;
      {
        std::unique_lock<std::mutex> l(mu);
        cv.wait(l, [&] { return stopping || !queue.empty(); });
        if (stopping) return;
        j = queue.front();
        queue.pop_front();
        running = j;
        j->state = JobState::running;
        j->started_at = j->stage_started_at = Clock::now();
        s = shapes[j->shape_id];
      }
      log("edit " + j->id + " running");
      auto progress = [&](const ProgressEvent& ev) {
        std::lock_guard<std::mutex> l(mu);
        if (ev.stage != j->stage || ev.step == 0) j->stage_started_at = Clock::now();
        j->stage = ev.stage;
        j->step = ev.step;
        j->total = ev.total;
      };
      JobState end = JobState::done;
      std::string error;
      std::vector<std::string> files;
      try {
        fs::create_directories(j->out.parent_path());
        files = backend->run_edit(s->info, j->request, j->out, progress, j->cancel);
      } catch (const Cancelled&) {
        end = JobState::cancelled;
      } catch (const std::exception& e) {
        end = JobState::failed;
        error = std::string("blendedpc: error: ") + e.what();
      }
      if (end != JobState::done) {  // nothing half-written stays (the outputs are published as a whole)
        std::error_code ec;
        fs::remove_all(j->out, ec);
      }
      std::lock_guard<std::mutex> l(mu);
      j->state = end;
      j->error = error;
      j->files = files;
      j->seconds = std::chrono::duration<double>(Clock::now() - j->started_at).count();
      running.reset();
      log("edit " + j->id + " " + state_name(end) + (error.empty() ? "" : ": " + error));
    }
  }
};

Server::Server(ServerOptions options, std::unique_ptr<EditBackend> backend) : m_(std::make_unique<Impl>()) {
  m_->opt = std::move(options);
  m_->backend = std::move(backend);
  if (!m_->backend) throw Error("serve", "no backend");
  if (m_->opt.max_queue < 1) throw InputError("--queue", "must be >= 1");
  if (m_->opt.work_dir.empty()) {
    m_->work = fs::temp_directory_path() / ("blendedpc-serve-" + std::to_string(::getpid()));
    m_->own_work = true;
    fs::remove_all(m_->work);
  } else {
    m_->work = m_->opt.work_dir;
  }
  fs::create_directories(m_->work);
  render::find_three_js();  // the viewer needs libjs-three: say so at start, not at the first view

  Impl* m = m_.get();
  auto& h = m->http;
  h.set_payload_max_length(m->opt.max_upload_bytes + (1u << 20));  // the file plus the form's other fields
  h.set_read_timeout(30, 0);
  h.set_write_timeout(30, 0);
  h.set_exception_handler([m](const httplib::Request&, httplib::Response& res, std::exception_ptr ep) {
    try {
      std::rethrow_exception(ep);
    } catch (const InputError& e) {
      fail(res, 400, e.what());
    } catch (const std::exception& e) {
      fail(res, 500, e.what());
    } catch (...) {
      fail(res, 500, "unknown error");
    }
  });
  h.set_error_handler([](const httplib::Request&, httplib::Response& res) {
    if (res.status == 413) fail(res, 413, "the upload is over the size limit");
    else if (res.body.empty()) fail(res, res.status, "HTTP " + std::to_string(res.status));
  });
  h.Get("/", [](const httplib::Request&, httplib::Response& res) {
    res.set_content(std::string(reinterpret_cast<const char*>(serve_app), serve_app_size), "text/html");
  });
  h.Get("/api/info", [m](const httplib::Request& q, httplib::Response& r) { m->on_info(q, r); });
  h.Post("/api/shape", [m](const httplib::Request& q, httplib::Response& r) { m->on_shape(q, r); });
  h.Get(R"(/api/shape/(s[0-9]+)/view\.html)", [m](const httplib::Request& q, httplib::Response& r) { m->on_shape_view(q, r); });
  h.Get("/api/part", [m](const httplib::Request& q, httplib::Response& r) { m->on_part(q, r); });
  h.Post("/api/edit", [m](const httplib::Request& q, httplib::Response& r) { m->on_edit(q, r); });
  h.Get(R"(/api/job/(j[0-9]+))", [m](const httplib::Request& q, httplib::Response& r) { m->on_job(q, r); });
  h.Post(R"(/api/job/(j[0-9]+)/cancel)", [m](const httplib::Request& q, httplib::Response& r) { m->on_cancel(q, r); });
  h.Get(R"(/api/job/(j[0-9]+)/view\.html)", [m](const httplib::Request& q, httplib::Response& r) { m->on_job_view(q, r); });
  h.Get(R"(/api/job/(j[0-9]+)/file/([A-Za-z0-9_.-]+))",
        [m](const httplib::Request& q, httplib::Response& r) { m->on_file(q, r); });
  m->worker = std::thread([m] { m->work_loop(); });
}

Server::~Server() {
  stop();
  if (m_->worker.joinable()) m_->worker.join();
  if (m_->own_work) {
    std::error_code ec;
    fs::remove_all(m_->work, ec);
  }
}

int Server::bind() {
  Impl& m = *m_;
  if (m.opt.port == 0) {
    m.bound_port = m.http.bind_to_any_port(m.opt.host);
    if (m.bound_port < 0) throw InputError("--host " + m.opt.host, "cannot listen on this address");
  } else {
    if (m.opt.port < 1 || m.opt.port > 65535) throw InputError("--port", "must be within 1..65535");
    if (!m.http.bind_to_port(m.opt.host, m.opt.port))
      throw InputError(m.opt.host + ":" + std::to_string(m.opt.port), "cannot listen (port in use, or not a local address)");
    m.bound_port = m.opt.port;
  }
  return m.bound_port;
}

void Server::serve() {
  if (m_->bound_port < 0) bind();
  m_->log("serving " + url() + " (" + m_->backend->description() + "; work folder " + m_->work.string() + ")");
  m_->http.listen_after_bind();
}

void Server::stop() {
  {
    std::lock_guard<std::mutex> l(m_->mu);
    m_->stopping = true;
    if (m_->running) m_->running->cancel = true;
    m_->cv.notify_all();
  }
  m_->http.stop();
}

int Server::port() const { return m_->bound_port; }
std::string Server::url() const {
  const std::string host = m_->opt.host.find(':') != std::string::npos ? "[" + m_->opt.host + "]" : m_->opt.host;
  return "http://" + host + ":" + std::to_string(m_->bound_port) + "/";
}

}  // namespace bpc::serve
