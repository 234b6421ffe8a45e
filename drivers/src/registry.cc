#include "toile/drivers/registry.h"

#include "toile/core/log.h"
#include "toile/drivers/aravis_camera.h"
#include "toile/drivers/display_projector.h"
#include "toile/drivers/lightcrafter.h"
#include "toile/drivers/modbus_arm.h"
#include "toile/drivers/v4l2_camera.h"

namespace toile::drivers {

Result<std::string> DriverName(const ConfigNode& section) {
  if (!section.yaml().IsMap()) {
    return std::unexpected(
        section.MakeError(ErrorCode::kInvalidArgument, "a device section must be a mapping"));
  }
  ConfigNode driver = section.Child("driver");
  if (!driver.defined()) {
    return std::unexpected(
        section.MakeError(ErrorCode::kNotFound, "missing required key 'driver'"));
  }
  std::string name;
  TOILE_RETURN_IF_ERROR(ReadScalar(driver, name));
  return name;
}

template <typename D>
Status DeviceRegistry::Register(Table<D>& table, DeviceKind kind, std::string driver,
                                std::string description, DeviceFactory<D> factory,
                                DeviceCheck check) {
  if (driver.empty() || !factory) {
    return MakeError(ErrorCode::kInvalidArgument, "a {} driver needs a name and a factory",
                     EnumToString(kind));
  }
  if (table.contains(driver)) {
    return MakeError(ErrorCode::kInvalidArgument, "{} driver '{}' is registered twice",
                     EnumToString(kind), driver);
  }
  table.emplace(std::move(driver),
                Entry<D>{std::move(description), std::move(factory), std::move(check)});
  return Ok();
}

template <typename D>
Result<const DeviceRegistry::Entry<D>*> DeviceRegistry::Find(const Table<D>& table, DeviceKind kind,
                                                             const ConfigNode& section) {
  TOILE_ASSIGN_OR_RETURN(std::string driver, DriverName(section));
  auto it = table.find(driver);
  if (it == table.end()) {
    std::string known;
    for (const auto& [name, entry] : table) known += (known.empty() ? "" : ", ") + name;
    return std::unexpected(section.Child("driver").MakeError(
        ErrorCode::kNotFound,
        fmt::format("no {} driver '{}' in this build (available: {})", EnumToString(kind), driver,
                    known.empty() ? "none" : known)));
  }
  return &it->second;
}

template <typename D>
Result<std::unique_ptr<D>> DeviceRegistry::Create(const Table<D>& table, DeviceKind kind,
                                                  const ConfigNode& section) {
  TOILE_ASSIGN_OR_RETURN(const Entry<D>* entry, Find(table, kind, section));
  TOILE_ASSIGN_OR_RETURN(std::string driver, DriverName(section));
  auto device = entry->factory(section);
  if (!device) {
    return std::unexpected(
        device.error().WithContext(fmt::format("opening {} '{}'", EnumToString(kind), driver)));
  }
  if (!*device) {
    return MakeError(ErrorCode::kInternal, "{} driver '{}' returned no device", EnumToString(kind),
                     driver);
  }
  Logger("drivers")->info("opened {}", (*device)->Identity().Describe(EnumToString(kind)));
  return device;
}

Status DeviceRegistry::RegisterCamera(std::string driver, std::string description,
                                      DeviceFactory<Camera> factory, DeviceCheck check) {
  return Register(cameras_, DeviceKind::kCamera, std::move(driver), std::move(description),
                  std::move(factory), std::move(check));
}
Status DeviceRegistry::RegisterProjector(std::string driver, std::string description,
                                         DeviceFactory<Projector> factory, DeviceCheck check) {
  return Register(projectors_, DeviceKind::kProjector, std::move(driver), std::move(description),
                  std::move(factory), std::move(check));
}
Status DeviceRegistry::RegisterLightArm(std::string driver, std::string description,
                                        DeviceFactory<LightArm> factory, DeviceCheck check) {
  return Register(light_arms_, DeviceKind::kLightArm, std::move(driver), std::move(description),
                  std::move(factory), std::move(check));
}

Result<std::string> DeviceRegistry::Check(DeviceKind kind, const ConfigNode& section) const {
  auto check = [&](const auto& table) -> Status {
    TOILE_ASSIGN_OR_RETURN(const auto* entry, Find(table, kind, section));
    if (!entry->check) {
      return std::unexpected(section.Child("driver").MakeError(
          ErrorCode::kUnsupported,
          "this driver's section cannot be checked without opening the device"));
    }
    return entry->check(section);
  };
  Status checked = Ok();
  switch (kind) {
    case DeviceKind::kCamera:
      checked = check(cameras_);
      break;
    case DeviceKind::kProjector:
      checked = check(projectors_);
      break;
    case DeviceKind::kLightArm:
      checked = check(light_arms_);
      break;
  }
  TOILE_RETURN_IF_ERROR(checked);
  return DriverName(section);
}

Result<std::unique_ptr<Camera>> DeviceRegistry::CreateCamera(const ConfigNode& section) const {
  return Create(cameras_, DeviceKind::kCamera, section);
}
Result<std::unique_ptr<Projector>> DeviceRegistry::CreateProjector(
    const ConfigNode& section) const {
  return Create(projectors_, DeviceKind::kProjector, section);
}
Result<std::unique_ptr<LightArm>> DeviceRegistry::CreateLightArm(const ConfigNode& section) const {
  return Create(light_arms_, DeviceKind::kLightArm, section);
}

std::vector<DeviceRegistry::DriverInfo> DeviceRegistry::Drivers(DeviceKind kind) const {
  std::vector<DriverInfo> out;
  auto collect = [&](const auto& table) {
    for (const auto& [name, entry] : table) out.push_back({name, entry.description});
  };
  switch (kind) {
    case DeviceKind::kCamera:
      collect(cameras_);
      break;
    case DeviceKind::kProjector:
      collect(projectors_);
      break;
    case DeviceKind::kLightArm:
      collect(light_arms_);
      break;
  }
  return out;
}

Status RegisterHardwareDrivers(DeviceRegistry& registry) {
  TOILE_RETURN_IF_ERROR(RegisterAravisDrivers(registry));
  TOILE_RETURN_IF_ERROR(RegisterV4l2Drivers(registry));
  TOILE_RETURN_IF_ERROR(RegisterDisplayDrivers(registry));
  TOILE_RETURN_IF_ERROR(RegisterLightCrafterDrivers(registry));
  return RegisterModbusArmDrivers(registry);
}

}  // namespace toile::drivers
