//! `hsmm-zenoh-bridge CONFIG.json5`: a zenoh runtime with the ROS 2 DDS plugin
//! (`plugins.ros2dds` in the config) declared statically, as upstream's
//! `zenoh-bridge-ros2dds` does. Timestamping is forced on (the plugin's
//! publication caches for TRANSIENT_LOCAL topics need it).
use zenoh::config::Config;
use zenoh::internal::{plugins::PluginsManager, runtime::RuntimeBuilder};
use zenoh_plugin_trait::Plugin;

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    zenoh::init_log_from_env_or("z=info");
    let path = std::env::args().nth(1).unwrap_or_else(|| {
        eprintln!("usage: hsmm-zenoh-bridge CONFIG.json5");
        std::process::exit(2)
    });
    let mut config = Config::from_file(&path).unwrap_or_else(|e| {
        eprintln!("{path}: {e}");
        std::process::exit(2)
    });
    for (key, value) in [
        ("timestamping/enabled", "true"),
        ("adminspace/enabled", "true"),
        ("plugins_loading/enabled", "true"),
    ] {
        config.insert_json5(key, value).unwrap();
    }
    tracing::info!(
        "hsmm-zenoh-bridge: zenoh-plugin-ros2dds {}",
        zenoh_plugin_ros2dds::ROS2Plugin::PLUGIN_LONG_VERSION
    );
    let mut mgr = PluginsManager::static_plugins_only();
    mgr.declare_static_plugin::<zenoh_plugin_ros2dds::ROS2Plugin, &str>("ros2dds", true);
    let mut runtime = match RuntimeBuilder::new(config)
        .plugins_manager(mgr)
        .build()
        .await
    {
        Ok(r) => r,
        Err(e) => {
            eprintln!("zenoh runtime: {e}");
            std::process::exit(1)
        }
    };
    if let Err(e) = runtime.start().await {
        eprintln!("zenoh runtime start: {e}");
        std::process::exit(1)
    }
    std::future::pending::<()>().await;
}
