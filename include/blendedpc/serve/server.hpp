#pragma once
// `blendedpc serve`: a local web app on one long-lived editing backend
// (backend.hpp). The page (src/serve/app.html) uploads or picks a shape, shows
// it segmented with its parts coloured, shows the part a prompt names before
// running, queues edits (t_r, seed, profile), polls their progress, shows the
// result in the edit viewer (render/viewer.hpp) and offers its files.
//
// HTTP: Debian's cpp-httplib (libcpp-httplib-dev), a small, well-kept
// HTTP/1.1 server with multipart uploads, so there is no HTTP code of ours.
// Progress is polled (GET /api/job/<id>, every few hundred ms) rather than
// streamed: no connection stays open, so stopping the server never waits on a
// client.
//
// Safety: bound to 127.0.0.1 unless told otherwise; uploads are limited in
// size and parsed by the project's strict readers (io::read_point_cloud) before
// they are kept; one edit runs at a time, the rest wait in a bounded queue; an
// edit that fails or is cancelled leaves no output folder (the backend writes
// atomically), and its error is shown on the page.
//
// API (JSON unless said):
//   GET  /                         the app page
//   GET  /api/info                 backend, categories, defaults, picks
//   POST /api/shape                multipart: file | pick, category, up, seed -> shape
//   GET  /api/shape/<id>/view.html the shape's model points coloured by part (viewer)
//   GET  /api/part?shape=&prompt=&part=   the part the prompt names
//   POST /api/edit                 form: shape, prompt, part, t_r, seed, profile -> job
//   GET  /api/job/<id>             state, stage, step, total, eta, error, files
//   POST /api/job/<id>/cancel
//   GET  /api/job/<id>/view.html   the result in the viewer
//   GET  /api/job/<id>/file/<name> download one output file
#include <cstddef>
#include <filesystem>
#include <memory>
#include <string>

#include "blendedpc/serve/backend.hpp"

namespace bpc::serve {

struct ServerOptions {
  std::string host = "127.0.0.1";
  int port = 8080;                          // 0 = any free port (see Server::port)
  std::filesystem::path work_dir;           // uploads and outputs; "" = a temporary folder removed at stop
  std::filesystem::path shapes_dir;         // shapes offered to pick ("" = none)
  std::size_t max_upload_bytes = 64u << 20; // 64 MiB
  int max_queue = 8;                        // edits waiting (the running one not counted)
  bool quiet = false;                       // no log lines on stderr
};

class Server {
 public:
  Server(ServerOptions options, std::unique_ptr<EditBackend> backend);
  ~Server();  // stops
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  // Binds (InputError when the address or port cannot be bound); returns the port.
  int bind();
  // Serves until stop() (from another thread or a signal watcher).
  void serve();
  void stop();
  int port() const;
  std::string url() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> m_;
};

}  // namespace bpc::serve
