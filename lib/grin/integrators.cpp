#include "grin/integrators.h"

#include "grin/settings.h"

#include <cstring>

namespace grin {

const char* integratorName(IntegratorType t) {
  switch (t) {
    case IntegratorType::Euler: return "euler";
    case IntegratorType::RK4: return "rk4";
    case IntegratorType::Sharma: return "sharma";
    case IntegratorType::Symplectic: return "symplectic";
    case IntegratorType::Adaptive: return "adaptive";
  }
  return "?";
}

std::string integratorNames(const char* separator) {
  std::string names;
  for (IntegratorType t : kIntegrators) names += (names.empty() ? "" : separator) + std::string(integratorName(t));
  return names;
}

bool parseIntegrator(const std::string& name, IntegratorType& out) {
  for (IntegratorType t : kIntegrators) {
    if (name == integratorName(t)) { out = t; return true; }
  }
  return false;
}

std::string integratorFault(const std::string& name, IntegratorType& out) {
  if (parseIntegrator(name, out)) return {};
  return "unknown integrator \"" + name + "\" (known: " + integratorNames() + ")";
}

int integratorOrder(IntegratorType t) {
  switch (t) {
    case IntegratorType::Euler: return 1;
    case IntegratorType::Adaptive: return 6;
    default: return 4;
  }
}

RKN64Tableau::RKN64Tableau() {
  std::memset(this, 0, sizeof(*this));
  const double r = std::sqrt(8581.0);
  c[0] = 0.0;
  c[1] = (209.0 - r) / 900.0;
  c[2] = (209.0 - r) / 450.0;
  c[3] = (209.0 + r) / 450.0;
  c[4] = 9.0 / 10.0;
  c[5] = 1.0;
  a[1][0] = (26131.0 - 209.0 * r) / 810000.0;
  a[2][0] = (26131.0 - 209.0 * r) / 607500.0;
  a[2][1] = (26131.0 - 209.0 * r) / 303750.0;
  a[3][0] = (980403512254.0 + 7781688431.0 * r) / 11694469921875.0;
  a[3][1] = -(1262884486208.0 + 15385481287.0 * r) / 11694469921875.0;
  a[3][2] = (7166233891441.0 + 78694563299.0 * r) / 46777879687500.0;
  a[4][0] = -9.0 * (329260.0 + 3181.0 * r) / 27040000.0;
  a[4][1] = 27.0 * (35129.0 + 3331.0 * r) / 13520000.0;
  a[4][2] = -27.0 * (554358343.0 + 31040327.0 * r) / 464060480000.0;
  a[4][3] = 153.0 * (8555257.0 - 67973.0 * r) / 2745920000.0;
  bbar[0] = 329.0 / 4212.0;
  bbar[1] = 0.0;
  bbar[2] = (84119543.0 + 366727.0 * r) / 409622616.0;
  bbar[3] = (84119543.0 - 366727.0 * r) / 409622616.0;
  bbar[4] = 200.0 / 17901.0;
  bbar[5] = 0.0;
  for (int j = 0; j < 5; ++j) a[5][j] = bbar[j];
  b[0] = 329.0 / 4212.0;
  b[1] = 0.0;
  b[2] = (389225579.0 + 96856.0 * r) / 1024056540.0;
  b[3] = (389225579.0 - 96856.0 * r) / 1024056540.0;
  b[4] = 2000.0 / 17901.0;
  b[5] = 1.0 / 20.0;
  // The embedded fourth-order weights.
  const double bbarStar[6] = {(2701.0 + 23.0 * r) / 4563.0, -(9829.0 + 131.0 * r) / 9126.0,
                              5.0 * (1798.0 + 17.0 * r) / 9126.0, 0.0, 0.0, 0.0};
  const double bStar[6] = {115.0 / 2106.0,
                           0.0,
                           (84119543.0 + 366727.0 * r) / 256014135.0,
                           (84119543.0 - 366727.0 * r) / 256014135.0,
                           6950.0 / 17901.0,
                           -1.0 / 10.0};
  for (int j = 0; j < 6; ++j) {
    ebar[j] = bbar[j] - bbarStar[j];
    e[j] = b[j] - bStar[j];
  }
}

const RKN64Tableau& rkn64() {
  static const RKN64Tableau table;
  return table;
}

}  // namespace grin
