#include "host/core/transfer.h"

#include "host/core/error.h"

namespace prt {

const char* to_string(TransferKind kind) {
  switch (kind) {
    case TransferKind::Diffuse: return "diffuse";
    case TransferKind::Exit: return "exit";
    case TransferKind::Incident: return "incident";
  }
  return "unknown";
}

TransferKind parse_transfer_kind(const std::string& name) {
  for (TransferKind k : {TransferKind::Diffuse, TransferKind::Exit, TransferKind::Incident})
    if (name == to_string(k)) return k;
  throw InputError(name, "unknown transfer kind (one of diffuse, exit, incident)");
}

bool valid_up_axis(char up) { return up == 'x' || up == 'y' || up == 'z'; }

}  // namespace prt
