// debunch: bus bunching control — simulate, evaluate, train, reproduce (SPEC 6).
#include <cstdio>
#include <exception>

#include "commands.hpp"
#include "debunch/error.hpp"
#include "debunch/parallel.hpp"

int main(int argc, char** argv) {
  const debunch::parallel::Session mpi(argc, argv);  // under mpirun: one of several ranks
  CLI::App app{
      "debunch: a looped, signalized bus corridor with holding, signal priority and cruise "
      "speed control, classic controllers and a DPPO-trained multi-strategy controller."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "debunch 0.1.0");
  debunch::cli::register_simulate(app);
  debunch::cli::register_evaluate(app);
  debunch::cli::register_bound(app);
  debunch::cli::register_sweep(app);
  register_train(app);
  register_reproduce(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const debunch::Error& e) {
    return debunch::parallel::fail(e.what(), 2);  // with MPI: ends every rank
  } catch (const std::exception& e) {
    return debunch::parallel::fail(std::string("internal error: ") + e.what(), 3);
  }
  return 0;
}
