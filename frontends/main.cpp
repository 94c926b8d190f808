#include <iostream>

#include "frontends/cli.h"
#ifdef AMORTILE_WITH_MPI
#include "frontends/mpi.h"
#endif

int main(int argc, char** argv) {
#ifdef AMORTILE_WITH_MPI
  if (amortile::launched_by_mpirun()) return amortile::run_mpi_cli(argc, argv, std::cout, std::cerr);
#endif
  return amortile::run_cli(argc, argv, std::cout, std::cerr);
}
