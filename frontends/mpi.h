#pragma once
// `mpirun -n N amortile render|batch|serve ...`: every rank reads its share of the table (of a
// --data pattern: whole files), renders its integer aggregate (or each lattice frame) on its own
// device, and the aggregates are summed exactly on rank 0, which shades and writes, or serves
// (frontends/mpi.cpp). Built only where CMake finds MPI (AMORTILE_MPI).
#include <ostream>

namespace amortile {

// Whether mpirun (Open MPI's, or another PMIx launcher) started this process: then main() calls
// run_mpi_cli, else run_cli (a plain `amortile render` never initialises MPI).
bool launched_by_mpirun();

// The program under mpirun; returns this rank's exit code (every rank returns the same one, and
// only rank 0 prints the error).
int run_mpi_cli(int argc, char** argv, std::ostream& out, std::ostream& err);

}  // namespace amortile
