// debunch: bus bunching control — simulate, evaluate, train, reproduce (SPEC 6).
#include <cstdio>
#include <exception>

#include "commands.hpp"
#include "debunch/error.hpp"

int main(int argc, char** argv) {
  CLI::App app{
      "debunch: a looped, signalized bus corridor with holding, signal priority and cruise "
      "speed control, classic controllers and a DPPO-trained multi-strategy controller."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "debunch 0.1.0");
  debunch::cli::register_simulate(app);
  debunch::cli::register_evaluate(app);
  debunch::cli::register_bound(app);
#ifdef DEBUNCH_HAVE_SERVE
  debunch::cli::register_serve(app);
  debunch::cli::register_replay(app);
#endif
  register_train(app);
  register_reproduce(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const debunch::Error& e) {
    std::fprintf(stderr, "debunch: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "debunch: internal error: %s\n", e.what());
    return 3;
  }
  return 0;
}
