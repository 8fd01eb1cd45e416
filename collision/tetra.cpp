#include "collision/tetra.h"

#define TETLIBRARY
#include <tetgen.h>

#include "core/error.h"

namespace waymark {

TetMesh tetrahedralize_surface(const std::vector<Eigen::Vector3d>& vertices,
                               const std::vector<std::array<int, 3>>& faces) {
  tetgenio in, out;
  in.firstnumber = 0;
  in.numberofpoints = static_cast<int>(vertices.size());
  in.pointlist = new REAL[vertices.size() * 3];
  for (std::size_t i = 0; i < vertices.size(); ++i)
    for (int k = 0; k < 3; ++k) in.pointlist[3 * i + static_cast<std::size_t>(k)] = vertices[i][k];
  in.numberoffacets = static_cast<int>(faces.size());
  in.facetlist = new tetgenio::facet[faces.size()];
  in.facetmarkerlist = nullptr;
  for (std::size_t i = 0; i < faces.size(); ++i) {
    tetgenio::facet& f = in.facetlist[i];
    f.numberofpolygons = 1;
    f.polygonlist = new tetgenio::polygon[1];
    f.numberofholes = 0;
    f.holelist = nullptr;
    f.polygonlist[0].numberofvertices = 3;
    f.polygonlist[0].vertexlist = new int[3];
    for (int k = 0; k < 3; ++k) f.polygonlist[0].vertexlist[k] = faces[i][static_cast<std::size_t>(k)];
  }
  char switches[] = "pQ";
  try {
    tetrahedralize(switches, &in, &out);
  } catch (...) {
    throw Error("TetGen failed to tetrahedralize a body capsule");
  }
  TetMesh m;
  for (int v = 0; v < out.numberofpoints; ++v)
    m.points.emplace_back(out.pointlist[3 * v], out.pointlist[3 * v + 1], out.pointlist[3 * v + 2]);
  for (int t = 0; t < out.numberoftetrahedra; ++t) {
    std::array<int, 4> q{};
    for (int k = 0; k < 4; ++k) q[static_cast<std::size_t>(k)] = out.tetrahedronlist[t * out.numberofcorners + k];
    m.tets.push_back(q);
  }
  return m;
}

}  // namespace waymark
