//! The Vulkan half of the `external-memory` backend: a logical device on the GPU whose
//! `deviceUUID` matches GL's and CL's, which allocates device-local memory that can be exported
//! as opaque POSIX file descriptors (`VK_KHR_external_memory_fd`).
//!
//! Vulkan draws nothing here; it is only the allocator both GL (`GL_EXT_memory_object_fd`) and
//! CL (`cl_khr_external_memory_opaque_fd`) can import from. The loader is opened at run time
//! (`ash::Entry::load`), so a machine without `libvulkan.so.1` gets a clean error, not a link
//! failure.

use std::ffi::CStr;
use std::os::fd::{FromRawFd, OwnedFd};

use ash::vk;

/// A 16-byte device UUID (`VkPhysicalDeviceIDProperties::deviceUUID`, `GL_DEVICE_UUID_EXT`,
/// `CL_DEVICE_UUID_KHR`: the same bytes name the same GPU).
pub type Uuid = [u8; 16];

/// The device extension the allocator needs.
pub const EXTERNAL_MEMORY_FD: &CStr = c"VK_KHR_external_memory_fd";

/// Lower-case hex, the way the probes print UUIDs.
pub fn uuid_hex(u: &Uuid) -> String {
    u.iter().map(|b| format!("{b:02x}")).collect()
}

/// One physical device as the loader lists it (for error messages and `pbrcl info`).
#[derive(Clone, Debug)]
pub struct PhysicalDeviceSummary {
    pub name: String,
    pub uuid: Uuid,
    pub api_version: u32,
    pub external_memory_fd: bool,
}

/// A logical Vulkan device on the GPU chosen by UUID.
pub struct VulkanDevice {
    // Field order is drop order for nothing here: `Drop` destroys device then instance, and the
    // entry (the loader library) is dropped after both.
    device: ash::Device,
    instance: ash::Instance,
    physical: vk::PhysicalDevice,
    memory_fd: ash::khr::external_memory_fd::Device,
    memory_properties: vk::PhysicalDeviceMemoryProperties,
    summary: PhysicalDeviceSummary,
    _entry: ash::Entry,
}

/// A `VkBuffer` bound to its own exportable `VkDeviceMemory`.
#[derive(Debug)]
pub struct ExportableBuffer {
    pub buffer: vk::Buffer,
    pub memory: vk::DeviceMemory,
    /// Bytes the caller asked for.
    pub bytes: u64,
    /// Bytes of the allocation (`VkMemoryRequirements::size`): what GL's import is told.
    pub allocation_size: u64,
    /// The driver asked for a dedicated allocation (GL must then set
    /// `GL_DEDICATED_MEMORY_OBJECT_EXT` before importing).
    pub dedicated: bool,
    /// The memory type is host-visible (lavapipe's is; NVIDIA's device-local one is not).
    pub host_visible: bool,
}

/// Why Vulkan cannot provide the shared memory: what is missing, or the call that failed.
#[derive(Debug, thiserror::Error)]
pub enum VulkanError {
    /// `ash::Entry::load`'s message.
    #[error("no Vulkan loader ({0}); install `libvulkan1` and the GPU's Vulkan driver (ICD)")]
    NoLoader(String),
    /// As `NoLoader`, for [`VulkanDevice::list`] (which needs no driver to answer).
    #[error("no Vulkan loader ({0}); install `libvulkan1`")]
    NoLoaderToList(String),
    /// `what`: the call (and its context); `result`: Vulkan's code.
    #[error("{what}: {result:?}")]
    Call { what: String, result: vk::Result },
    #[error("the Vulkan loader offers {major}.{minor}; external memory needs Vulkan 1.1")]
    OldLoader { major: u32, minor: u32 },
    /// `seen`: "NAME (UUID)" of every device Vulkan lists.
    #[error(
        "no Vulkan device has UUID {} (the GL/CL device); Vulkan lists: {}",
        uuid_hex(.uuid),
        if .seen.is_empty() { "none".to_string() } else { .seen.join(", ") }
    )]
    NoUuid { uuid: Uuid, seen: Vec<String> },
    #[error("Vulkan device {0} is only Vulkan 1.0")]
    Vulkan10(String),
    #[error("Vulkan device {device} lacks {}", EXTERNAL_MEMORY_FD.to_string_lossy())]
    NoExternalMemoryFd { device: String },
    #[error("{device} cannot export buffer memory as an opaque fd (features {features:?})")]
    NotExportable {
        device: String,
        features: vk::ExternalMemoryFeatureFlags,
    },
    #[error("{device}: no device-local memory type fits the buffer (bits {bits:#x})")]
    NoMemoryType { device: String, bits: u32 },
    #[error("vkGetMemoryFdKHR returned fd {0}")]
    BadFd(i32),
}

fn vk_err(what: &str, r: vk::Result) -> VulkanError {
    VulkanError::Call {
        what: what.to_string(),
        result: r,
    }
}

fn c_name(raw: &[std::ffi::c_char]) -> String {
    // SAFETY: the arrays come from Vulkan structs whose strings are NUL-terminated within
    // their fixed size; `from_bytes_until_nul` below never reads past the slice.
    let bytes: &[u8] = unsafe { std::slice::from_raw_parts(raw.as_ptr().cast(), raw.len()) };
    CStr::from_bytes_until_nul(bytes)
        .map(|c| c.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Makes one Vulkan instance that lives until the process exits. Why: on NVIDIA (driver
/// 580.159, H200, EGL device platform) destroying the process's *last* Vulkan instance
/// uninitialises the EGL display GL runs on, and every later GL call fails
/// (`EGL_NOT_INITIALIZED`): `interop-probe`'s teardown check found it when a second
/// external-memory backend was destroyed after the first (Smithay issue #1804 reports the same
/// driver family). With this instance kept, no teardown is ever the last. It costs one
/// instance (no device, no memory) per process.
fn keep_one_instance(entry: &ash::Entry) {
    static KEPT: std::sync::Once = std::sync::Once::new();
    KEPT.call_once(|| {
        let app = vk::ApplicationInfo::default().api_version(vk::API_VERSION_1_1);
        let info = vk::InstanceCreateInfo::default().application_info(&app);
        // SAFETY: a plain instance through a valid entry; it is never destroyed, and the entry
        // (the loader library) is leaked with it so the library stays loaded.
        match unsafe { entry.create_instance(&info, None) } {
            // `ash::Instance` has no Drop: the handle simply goes unused. The entry's clone
            // holds the loader library open.
            Ok(_instance) => std::mem::forget(entry.clone()),
            Err(r) => log::debug!("vulkan: no keep-alive instance ({r:?})"),
        }
    });
}

impl VulkanDevice {
    /// Opens the loader, makes a Vulkan 1.1 instance, and creates a device on the physical
    /// device whose `deviceUUID` is `uuid`, with `VK_KHR_external_memory_fd` enabled.
    /// Every refusal is an `Err` that says why (no loader, no driver, no match, no extension).
    pub fn with_uuid(uuid: &Uuid) -> Result<VulkanDevice, VulkanError> {
        // SAFETY: loads `libvulkan.so.1` with dlopen; the Khronos loader has no initialisers
        // with preconditions. The entry is kept alive in the struct while any handle lives.
        let entry =
            unsafe { ash::Entry::load() }.map_err(|e| VulkanError::NoLoader(e.to_string()))?;
        keep_one_instance(&entry);
        // SAFETY: plain queries/creation through a valid entry; create infos live across calls.
        unsafe {
            let version = entry
                .try_enumerate_instance_version()
                .map_err(|r| vk_err("vkEnumerateInstanceVersion", r))?
                .unwrap_or(vk::API_VERSION_1_0);
            if version < vk::API_VERSION_1_1 {
                return Err(VulkanError::OldLoader {
                    major: vk::api_version_major(version),
                    minor: vk::api_version_minor(version),
                });
            }
            let app = vk::ApplicationInfo::default()
                .application_name(c"pbrcl")
                .engine_name(c"pbrcl")
                .api_version(vk::API_VERSION_1_1);
            let info = vk::InstanceCreateInfo::default().application_info(&app);
            let instance = entry
                .create_instance(&info, None)
                .map_err(|r| vk_err("vkCreateInstance (is a Vulkan driver installed?)", r))?;
            match Self::on_instance(&instance, uuid) {
                Ok((physical, device, summary)) => {
                    let memory_fd = ash::khr::external_memory_fd::Device::new(&instance, &device);
                    let memory_properties =
                        instance.get_physical_device_memory_properties(physical);
                    Ok(VulkanDevice {
                        device,
                        instance,
                        physical,
                        memory_fd,
                        memory_properties,
                        summary,
                        _entry: entry,
                    })
                }
                Err(e) => {
                    instance.destroy_instance(None);
                    Err(e)
                }
            }
        }
    }

    /// Lists the physical devices with their UUIDs, or says why it cannot.
    pub fn list() -> Result<Vec<PhysicalDeviceSummary>, VulkanError> {
        // SAFETY: as in `with_uuid`; the instance is destroyed before returning.
        unsafe {
            let entry =
                ash::Entry::load().map_err(|e| VulkanError::NoLoaderToList(e.to_string()))?;
            keep_one_instance(&entry);
            let app = vk::ApplicationInfo::default().api_version(vk::API_VERSION_1_1);
            let info = vk::InstanceCreateInfo::default().application_info(&app);
            let instance = entry
                .create_instance(&info, None)
                .map_err(|r| vk_err("vkCreateInstance", r))?;
            let out = Self::summaries(&instance);
            instance.destroy_instance(None);
            out.map(|v| v.into_iter().map(|(_, s)| s).collect())
        }
    }

    unsafe fn summaries(
        instance: &ash::Instance,
    ) -> Result<Vec<(vk::PhysicalDevice, PhysicalDeviceSummary)>, VulkanError> {
        let physicals = instance
            .enumerate_physical_devices()
            .map_err(|r| vk_err("vkEnumeratePhysicalDevices", r))?;
        let mut out = Vec::with_capacity(physicals.len());
        for pd in physicals {
            let props = instance.get_physical_device_properties(pd);
            let mut id = vk::PhysicalDeviceIDProperties::default();
            if props.api_version >= vk::API_VERSION_1_1 {
                let mut p2 = vk::PhysicalDeviceProperties2::default().push_next(&mut id);
                instance.get_physical_device_properties2(pd, &mut p2);
            }
            let external_memory_fd = instance
                .enumerate_device_extension_properties(pd)
                .map(|exts| {
                    exts.iter().any(|e| {
                        e.extension_name_as_c_str()
                            .is_ok_and(|n| n == EXTERNAL_MEMORY_FD)
                    })
                })
                .unwrap_or(false);
            out.push((
                pd,
                PhysicalDeviceSummary {
                    name: c_name(&props.device_name),
                    uuid: id.device_uuid,
                    api_version: props.api_version,
                    external_memory_fd,
                },
            ));
        }
        Ok(out)
    }

    unsafe fn on_instance(
        instance: &ash::Instance,
        uuid: &Uuid,
    ) -> Result<(vk::PhysicalDevice, ash::Device, PhysicalDeviceSummary), VulkanError> {
        let all = Self::summaries(instance)?;
        let Some((pd, summary)) = all.iter().find(|(_, s)| &s.uuid == uuid).cloned() else {
            let seen = all
                .iter()
                .map(|(_, s)| format!("{} ({})", s.name, uuid_hex(&s.uuid)))
                .collect::<Vec<_>>();
            return Err(VulkanError::NoUuid { uuid: *uuid, seen });
        };
        if summary.api_version < vk::API_VERSION_1_1 {
            return Err(VulkanError::Vulkan10(summary.name));
        }
        if !summary.external_memory_fd {
            return Err(VulkanError::NoExternalMemoryFd {
                device: summary.name,
            });
        }
        // One queue is mandatory for vkCreateDevice; nothing is ever submitted to it.
        let priorities = [1.0f32];
        let queues = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(0)
            .queue_priorities(&priorities)];
        let extensions = [EXTERNAL_MEMORY_FD.as_ptr()];
        let info = vk::DeviceCreateInfo::default()
            .queue_create_infos(&queues)
            .enabled_extension_names(&extensions);
        let device = instance
            .create_device(pd, &info, None)
            .map_err(|r| vk_err(&format!("vkCreateDevice on {}", summary.name), r))?;
        Ok((pd, device, summary))
    }

    pub fn summary(&self) -> &PhysicalDeviceSummary {
        &self.summary
    }

    /// Allocates `bytes` of device-local memory that can be exported as an opaque fd, bound to
    /// a buffer usable as storage and vertex buffer.
    pub fn allocate_exportable(&self, bytes: u64) -> Result<ExportableBuffer, VulkanError> {
        let bytes = bytes.max(16);
        let handle = vk::ExternalMemoryHandleTypeFlags::OPAQUE_FD;
        let usage = vk::BufferUsageFlags::STORAGE_BUFFER
            | vk::BufferUsageFlags::VERTEX_BUFFER
            | vk::BufferUsageFlags::TRANSFER_SRC
            | vk::BufferUsageFlags::TRANSFER_DST;
        // SAFETY: all handles belong to this device/instance; the create infos outlive the
        // calls; on every error path what was created is destroyed again.
        unsafe {
            let query = vk::PhysicalDeviceExternalBufferInfo::default()
                .usage(usage)
                .handle_type(handle);
            let mut props = vk::ExternalBufferProperties::default();
            self.instance
                .get_physical_device_external_buffer_properties(self.physical, &query, &mut props);
            let features = props.external_memory_properties.external_memory_features;
            if !features.contains(vk::ExternalMemoryFeatureFlags::EXPORTABLE) {
                return Err(VulkanError::NotExportable {
                    device: self.summary.name.clone(),
                    features,
                });
            }
            let dedicated = features.contains(vk::ExternalMemoryFeatureFlags::DEDICATED_ONLY);
            let mut external = vk::ExternalMemoryBufferCreateInfo::default().handle_types(handle);
            let info = vk::BufferCreateInfo::default()
                .size(bytes)
                .usage(usage)
                .sharing_mode(vk::SharingMode::EXCLUSIVE)
                .push_next(&mut external);
            let buffer = self
                .device
                .create_buffer(&info, None)
                .map_err(|r| vk_err("vkCreateBuffer", r))?;
            let req = self.device.get_buffer_memory_requirements(buffer);
            let Some((type_index, host_visible)) = self.memory_type(req.memory_type_bits) else {
                self.device.destroy_buffer(buffer, None);
                return Err(VulkanError::NoMemoryType {
                    device: self.summary.name.clone(),
                    bits: req.memory_type_bits,
                });
            };
            let mut export = vk::ExportMemoryAllocateInfo::default().handle_types(handle);
            let mut dedicated_info = vk::MemoryDedicatedAllocateInfo::default().buffer(buffer);
            let mut alloc = vk::MemoryAllocateInfo::default()
                .allocation_size(req.size)
                .memory_type_index(type_index)
                .push_next(&mut export);
            if dedicated {
                alloc = alloc.push_next(&mut dedicated_info);
            }
            let memory = match self.device.allocate_memory(&alloc, None) {
                Ok(m) => m,
                Err(r) => {
                    self.device.destroy_buffer(buffer, None);
                    return Err(vk_err(&format!("vkAllocateMemory ({} bytes)", req.size), r));
                }
            };
            if let Err(r) = self.device.bind_buffer_memory(buffer, memory, 0) {
                self.device.destroy_buffer(buffer, None);
                self.device.free_memory(memory, None);
                return Err(vk_err("vkBindBufferMemory", r));
            }
            Ok(ExportableBuffer {
                buffer,
                memory,
                bytes,
                allocation_size: req.size,
                dedicated,
                host_visible,
            })
        }
    }

    /// First device-local type in `bits` (host-visible or not), and whether it is host-visible.
    fn memory_type(&self, bits: u32) -> Option<(u32, bool)> {
        let mp = &self.memory_properties;
        (0..mp.memory_type_count)
            .filter(|&i| bits & (1 << i) != 0)
            .map(|i| (i, mp.memory_types[i as usize].property_flags))
            .find(|(_, f)| f.contains(vk::MemoryPropertyFlags::DEVICE_LOCAL))
            .map(|(i, f)| (i, f.contains(vk::MemoryPropertyFlags::HOST_VISIBLE)))
    }

    /// A new opaque fd for `buffer`'s memory, owned by the caller until an import takes it.
    pub fn export_fd(&self, buffer: &ExportableBuffer) -> Result<OwnedFd, VulkanError> {
        let info = vk::MemoryGetFdInfoKHR::default()
            .memory(buffer.memory)
            .handle_type(vk::ExternalMemoryHandleTypeFlags::OPAQUE_FD);
        // SAFETY: the memory was allocated on this device with OPAQUE_FD export enabled.
        let fd = unsafe { self.memory_fd.get_memory_fd(&info) }
            .map_err(|r| vk_err("vkGetMemoryFdKHR", r))?;
        if fd < 0 {
            return Err(VulkanError::BadFd(fd));
        }
        // SAFETY: vkGetMemoryFdKHR hands a fresh descriptor's ownership to the caller.
        Ok(unsafe { OwnedFd::from_raw_fd(fd) })
    }

    /// Reads the first `len` bytes through a host mapping, where the memory type is host-visible
    /// (tests on lavapipe use it to see what GL wrote). `None` when it is not mappable.
    pub fn read_mapped(&self, buffer: &ExportableBuffer, len: usize) -> Option<Vec<u8>> {
        if !buffer.host_visible || len as u64 > buffer.allocation_size {
            return None;
        }
        // SAFETY: host-visible memory of this device, mapped over its allocated range and
        // unmapped before returning; only `len` bytes (checked above) are read.
        unsafe {
            let ptr = self
                .device
                .map_memory(
                    buffer.memory,
                    0,
                    vk::WHOLE_SIZE,
                    vk::MemoryMapFlags::empty(),
                )
                .ok()?;
            let out = std::slice::from_raw_parts(ptr.cast::<u8>(), len).to_vec();
            self.device.unmap_memory(buffer.memory);
            Some(out)
        }
    }

    /// Destroys the buffer and frees its memory. Every importer (GL memory object, CL mem)
    /// keeps its own reference to the payload, but pbrcl frees the Vulkan side last anyway.
    pub fn free(&self, buffer: ExportableBuffer) {
        // SAFETY: both handles were created on this device and are not used after this.
        unsafe {
            self.device.destroy_buffer(buffer.buffer, None);
            self.device.free_memory(buffer.memory, None);
        }
    }
}

impl Drop for VulkanDevice {
    fn drop(&mut self) {
        // SAFETY: nothing was submitted; buffers are freed by their owners before this (and a
        // leaked one is reclaimed with the device). Device before instance, as Vulkan requires.
        unsafe {
            let _ = self.device.device_wait_idle();
            self.device.destroy_device(None);
            self.instance.destroy_instance(None);
        }
    }
}
