fn main() -> anyhow::Result<()> {
    let cfg = uavbeam::config::Config::from_sources(None)?;
    let o = uavbeam::service::ServiceOptions::from_config(&cfg)?;
    let r = uavbeam::service::ingest_bench::run(&o, &[200_000.0, 400_000.0], 2.0, 64, 4)?;
    println!("{}", serde_json::to_string_pretty(&r)?);
    Ok(())
}
