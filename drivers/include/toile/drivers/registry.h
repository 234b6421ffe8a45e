// Creates devices from their driver name and their configuration section:
//
//   DeviceRegistry registry;
//   RegisterSimDrivers(registry);               // each driver module offers one such function
//   auto camera = registry.CreateCamera(config_node);   // node holds `driver: aravis` and its keys
//
// Registration is explicit (no static initialisers), so a program holds exactly the drivers it
// links.
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "toile/core/config.h"
#include "toile/drivers/camera.h"
#include "toile/drivers/light_arm.h"
#include "toile/drivers/projector.h"

namespace toile::drivers {

enum class DeviceKind { kCamera, kProjector, kLightArm };

}  // namespace toile::drivers

template <>
struct toile::EnumNames<toile::drivers::DeviceKind> {
  using K = toile::drivers::DeviceKind;
  static constexpr std::pair<K, std::string_view> kValues[] = {
      {K::kCamera, "camera"}, {K::kProjector, "projector"}, {K::kLightArm, "light arm"}};
};

namespace toile::drivers {

template <typename D>
using DeviceFactory = std::function<Result<std::unique_ptr<D>>(const ConfigNode& section)>;
// Reads and validates a section as the factory would, opening nothing (toiled --check-config).
using DeviceCheck = std::function<Status(const ConfigNode& section)>;
// The check of a driver whose options `read(section)` reads and validates.
template <typename Read>
DeviceCheck CheckByReading(Read read) {
  return [read](const ConfigNode& section) -> Status {
    if (auto options = read(section); !options) return std::unexpected(options.error());
    return Ok();
  };
}

class DeviceRegistry {
 public:
  Status RegisterCamera(std::string driver, std::string description, DeviceFactory<Camera> factory,
                        DeviceCheck check = {});
  Status RegisterProjector(std::string driver, std::string description,
                           DeviceFactory<Projector> factory, DeviceCheck check = {});
  Status RegisterLightArm(std::string driver, std::string description,
                          DeviceFactory<LightArm> factory, DeviceCheck check = {});

  // `section` is a mapping with a `driver` key naming a registered driver; the driver reads the
  // rest. Errors name the config key and line and, for an unknown driver, list the known ones.
  Result<std::unique_ptr<Camera>> CreateCamera(const ConfigNode& section) const;
  Result<std::unique_ptr<Projector>> CreateProjector(const ConfigNode& section) const;
  Result<std::unique_ptr<LightArm>> CreateLightArm(const ConfigNode& section) const;
  // The section read and validated by its driver without opening the device: the same errors as
  // Create gives for a bad section. A driver registered without a check is said so. The driver's
  // name when it holds.
  Result<std::string> Check(DeviceKind kind, const ConfigNode& section) const;

  struct DriverInfo {
    std::string name;
    std::string description;
  };
  std::vector<DriverInfo> Drivers(DeviceKind kind) const;

 private:
  template <typename D>
  struct Entry {
    std::string description;
    DeviceFactory<D> factory;
    DeviceCheck check;
  };
  template <typename D>
  using Table = std::map<std::string, Entry<D>, std::less<>>;

  template <typename D>
  static Status Register(Table<D>& table, DeviceKind kind, std::string driver,
                         std::string description, DeviceFactory<D> factory, DeviceCheck check);
  template <typename D>
  static Result<const Entry<D>*> Find(const Table<D>& table, DeviceKind kind,
                                      const ConfigNode& section);
  template <typename D>
  static Result<std::unique_ptr<D>> Create(const Table<D>& table, DeviceKind kind,
                                           const ConfigNode& section);

  Table<Camera> cameras_;
  Table<Projector> projectors_;
  Table<LightArm> light_arms_;
};

// Reads the `driver` key of a device section.
Result<std::string> DriverName(const ConfigNode& section);

// Registers every hardware driver of this build: aravis and v4l2 cameras, display and
// lightcrafter projectors, modbus-tcp and modbus-rtu light arms.
Status RegisterHardwareDrivers(DeviceRegistry& registry);

}  // namespace toile::drivers
