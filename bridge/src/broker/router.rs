//! `bridge router`: a Zenoh router in this process (TCP, multicast scouting off), for a bench,
//! a test or a small field set-up without `zenohd`. It routes; it stores nothing.

use std::time::Duration;

/// `bridge router`'s options.
#[derive(Debug, Clone, clap::Args)]
pub struct RouterArgs {
    /// Where to listen (repeatable), e.g. tcp/127.0.0.1:7447.
    #[arg(long, default_value = "tcp/127.0.0.1:7447")]
    pub listen: Vec<String>,
    /// How soon the clients count this router gone when it goes silent (s).
    #[arg(long, default_value_t = 2.0)]
    pub lease_s: f64,
}

/// Opens the router; it runs until the returned session is closed or dropped.
pub async fn open(args: &RouterArgs) -> Result<zenoh::Session, String> {
    let lease = Duration::try_from_secs_f64(args.lease_s).map_err(|e| format!("--lease-s: {e}"))?;
    let cfg = super::router_config(&args.listen, lease).map_err(|e| e.to_string())?;
    zenoh::open(cfg).await.map_err(|e| {
        format!(
            "cannot listen on {}: {e} (another router there? choose another port with --listen)",
            args.listen.join(", ")
        )
    })
}
