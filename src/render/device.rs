//! Adapter selection and device creation.

use std::sync::{Arc, Mutex, PoisonError};

use super::error::RenderError;

pub(super) const COLOUR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
/// Ids travel through an `R32Float` attachment under MSAA: `R32Uint` is not multisampled on
/// every adapter, `R32Float` is, and integers below 2^24 are exact in it.
pub(super) const ID_MS_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Float;
pub(super) const ID_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Uint;
pub(super) const LINEAR_DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Float;
pub(super) const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Every attachment format the passes draw into, and whether it is multisampled when the
/// renderer is (adapter choice skips adapters that cannot render one of them).
pub(super) const ATTACHMENTS: [(wgpu::TextureFormat, bool); 5] = [
    (COLOUR_FORMAT, true),
    (ID_MS_FORMAT, true),
    (DEPTH_FORMAT, true),
    (ID_FORMAT, false),
    (LINEAR_DEPTH_FORMAT, false),
];

/// How to choose the graphics adapter.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum AdapterChoice {
    /// `HANDME_ADAPTER` (a case-insensitive substring of the adapter name) if set and not
    /// empty, otherwise the best adapter: discrete, then integrated, then virtual, then CPU
    /// (Vulkan preferred over other backends at equal type; OpenGL only when nothing else
    /// exists).
    #[default]
    FromEnv,
    /// The best adapter regardless of the environment.
    Best,
    /// The best adapter whose name contains this case-insensitive substring.
    NameContains(String),
}

/// One line describing an adapter: name, type, backend and driver.
pub fn adapter_summary(info: &wgpu::AdapterInfo) -> String {
    format!(
        "{} ({:?}, {:?}, driver {} {})",
        info.name, info.device_type, info.backend, info.driver, info.driver_info
    )
    .trim_end()
    .to_string()
}

fn type_rank(t: wgpu::DeviceType) -> u8 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Cpu => 3,
        wgpu::DeviceType::Other => 4,
    }
}

fn backend_rank(b: wgpu::Backend) -> u8 {
    match b {
        wgpu::Backend::Vulkan => 0,
        wgpu::Backend::Metal => 1,
        wgpu::Backend::Dx12 => 2,
        wgpu::Backend::Gl => 3,
        _ => 4,
    }
}

/// An instance for `backends`, unless `WGPU_BACKEND` chooses (then the environment wins).
fn instance(backends: wgpu::Backends) -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
    if std::env::var_os("WGPU_BACKEND").is_none() {
        desc.backends = backends;
    }
    wgpu::Instance::new(desc)
}

/// Every adapter wgpu finds, best first (the order [`AdapterChoice::Best`] uses). OpenGL
/// adapters are only looked for when no Vulkan, Metal or DX12 adapter exists (or when
/// `WGPU_BACKEND` asks for them).
pub fn list_adapters() -> Vec<wgpu::AdapterInfo> {
    sorted_adapters().iter().map(|a| a.get_info()).collect()
}

fn sorted_adapters() -> Vec<wgpu::Adapter> {
    let mut adapters = Vec::new();
    for backends in [wgpu::Backends::PRIMARY, wgpu::Backends::SECONDARY] {
        let instance = instance(backends);
        adapters = pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()));
        if !adapters.is_empty() {
            break;
        }
    }
    adapters.sort_by_key(|a| {
        let i = a.get_info();
        (type_rank(i.device_type), backend_rank(i.backend), i.name)
    });
    adapters
}

/// Why `adapter` cannot run the renderer at `samples` samples a pixel (a format it cannot
/// render to, such as `R32Float` on OpenGL ES), or `None` when it can.
fn unusable(adapter: &wgpu::Adapter, samples: u32) -> Option<String> {
    let missing: Vec<String> = ATTACHMENTS
        .iter()
        .filter_map(|&(format, multisampled)| {
            let f = adapter.get_texture_format_features(format);
            let n = if multisampled { samples } else { 1 };
            let ok = f
                .allowed_usages
                .contains(wgpu::TextureUsages::RENDER_ATTACHMENT)
                && f.flags.sample_count_supported(n);
            (!ok).then(|| format!("{format:?} with {n} sample(s)"))
        })
        .collect();
    (!missing.is_empty()).then(|| format!("cannot render to {}", missing.join(", ")))
}

/// An adapter with its device and queue.
pub(crate) struct Gpu {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    /// What the device reported outside an error scope (wgpu's default handler panics
    /// instead), taken by [`Gpu::check`].
    errors: Arc<Mutex<Vec<String>>>,
}

/// Device errors kept between two checks (any later ones become one "and more").
const MAX_KEPT_ERRORS: usize = 4;

impl Gpu {
    /// The errors the device reported since the last check (validation, out of memory), as
    /// one [`RenderError::Device`] naming what was being done.
    pub fn check(&self, during: &str) -> Result<(), RenderError> {
        let mut errors = self.errors.lock().unwrap_or_else(PoisonError::into_inner);
        if errors.is_empty() {
            return Ok(());
        }
        let message = errors.join("; ");
        errors.clear();
        Err(RenderError::Device {
            during: during.to_string(),
            message,
        })
    }
}

/// Opens the best adapter `choice` allows that can render `samples` samples a pixel into
/// every attachment format; adapters that cannot are skipped, and named with the reason in
/// the error when none is left.
pub(crate) fn open(choice: &AdapterChoice, samples: u32) -> Result<Gpu, RenderError> {
    let wanted = match choice {
        AdapterChoice::FromEnv => std::env::var("HANDME_ADAPTER")
            .ok()
            .filter(|s| !s.trim().is_empty()),
        AdapterChoice::Best => None,
        AdapterChoice::NameContains(s) => Some(s.clone()),
    };
    let checked: Vec<(wgpu::Adapter, Option<String>)> = sorted_adapters()
        .into_iter()
        .map(|a| {
            let why = unusable(&a, samples);
            (a, why)
        })
        .collect();
    let found: Vec<String> = checked
        .iter()
        .map(|(a, why)| {
            let summary = adapter_summary(&a.get_info());
            match why {
                Some(why) => format!("{summary}, unusable: {why}"),
                None => summary,
            }
        })
        .collect();
    let adapter = checked.into_iter().find_map(|(a, why)| {
        let named = match &wanted {
            None => true,
            Some(w) => a
                .get_info()
                .name
                .to_lowercase()
                .contains(&w.trim().to_lowercase()),
        };
        (named && why.is_none()).then_some(a)
    });
    let Some(adapter) = adapter else {
        return Err(RenderError::NoAdapter { wanted, found });
    };
    let info = adapter.get_info();
    let limits = wgpu::Limits::default().using_resolution(adapter.limits());
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("handme-render"),
        required_features: wgpu::Features::empty(),
        required_limits: limits,
        ..Default::default()
    }))
    .map_err(|e| RenderError::RequestDevice {
        adapter: info.name.clone(),
        message: e.to_string(),
    })?;
    let errors = Arc::new(Mutex::new(Vec::new()));
    let sink = Arc::clone(&errors);
    device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
        let mut kept = sink.lock().unwrap_or_else(PoisonError::into_inner);
        match kept.len() {
            n if n < MAX_KEPT_ERRORS => kept.push(e.to_string()),
            MAX_KEPT_ERRORS => kept.push("and more".to_string()),
            _ => {}
        }
    }));
    Ok(Gpu {
        device,
        queue,
        info,
        errors,
    })
}
