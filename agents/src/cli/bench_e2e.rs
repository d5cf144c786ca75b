//! `same bench e2e`: the latency from a complaint to its probe initialization at the robot's
//! side, over loopback Zenoh with the real agents as processes (a router, `same cloud`,
//! `same edge`), with and without the LLM, beside the stage times the messages carry; and
//! the agents' resident memory after the run. The observations are **synthetic**.

use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

use same_schemas::{
    AgentRole, Complaint, ComplaintId, KeyFilter, MessageKind, ProbeInitialization, Route,
    SCHEMA_VERSION, Sender, SenderRole,
};

use super::ground::{LlmSwitch, Method};
use crate::demo;
use crate::runtime::liveliness::Presence;
use crate::runtime::{Bus, Mode, ZenohArgs};

/// Options of `same bench e2e`.
#[derive(Debug, clap::Args)]
pub struct E2eArgs {
    /// Complaints per configuration (each in its own session).
    #[arg(long, default_value_t = 20)]
    pub complaints: usize,
    /// Retrieval method of the cloud agent.
    #[arg(long, value_enum, default_value_t = Method::Dense)]
    pub method: Method,
    /// Also run with the LLM on.
    #[arg(long)]
    pub with_llm: bool,
}

struct Agent(Child);

impl Drop for Agent {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

impl Agent {
    fn spawn(args: &[&str]) -> anyhow::Result<Self> {
        Ok(Self(
            Command::new(std::env::current_exe()?)
                .args(args)
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()?,
        ))
    }

    /// Resident memory, MiB (Linux `/proc`).
    fn rss_mib(&self) -> Option<f64> {
        crate::memory::resident_bytes(self.0.id()).map(|b| b as f64 / (1024.0 * 1024.0))
    }
}

/// One configuration's figures.
struct Run {
    label: String,
    e2e_ms: Vec<f64>,
    stage_ms: std::collections::BTreeMap<String, Vec<f64>>,
    cloud_rss_mib: Option<f64>,
    edge_rss_mib: Option<f64>,
}

fn as_strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

fn percentile(v: &[f64], p: f64) -> f64 {
    same_schemas::stats::quantile(v, p).unwrap_or(f64::NAN)
}

pub fn run(args: &E2eArgs) -> anyhow::Result<ExitCode> {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let mut runs = vec![runtime.block_on(one(args, LlmSwitch::Off))?];
    if args.with_llm {
        runs.push(runtime.block_on(one(args, LlmSwitch::On))?);
    }
    println!(
        "same bench e2e: {} complaints per row, loopback Zenoh, agents as processes, synthetic observations\n",
        args.complaints
    );
    println!(
        "| configuration | e2e p50 ms | e2e p99 ms | stage p50 ms | cloud RSS MiB | edge RSS MiB |"
    );
    println!("|---|---:|---:|---|---:|---:|");
    for r in &runs {
        let stages: Vec<String> = r
            .stage_ms
            .iter()
            .map(|(k, v)| format!("{k} {:.1}", percentile(v, 0.5)))
            .collect();
        let mib = |m: Option<f64>| m.map_or("n/a".to_owned(), |m| format!("{m:.0}"));
        println!(
            "| {} | {:.1} | {:.1} | {} | {} | {} |",
            r.label,
            percentile(&r.e2e_ms, 0.5),
            percentile(&r.e2e_ms, 0.99),
            stages.join(", "),
            mib(r.cloud_rss_mib),
            mib(r.edge_rss_mib)
        );
    }
    Ok(ExitCode::SUCCESS)
}

async fn one(args: &E2eArgs, llm: LlmSwitch) -> anyhow::Result<Run> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let client = |verb: &[&str]| {
        let mut a = vec![
            "--mode",
            "client",
            "--no-multicast",
            "--connect",
            ep.as_str(),
        ];
        a.extend_from_slice(verb);
        a.iter().map(|s| (*s).to_owned()).collect::<Vec<String>>()
    };
    let _router = Agent::spawn(&["--loopback", "--listen", &ep, "router"])?;
    tokio::time::sleep(Duration::from_millis(300)).await;
    let method = match args.method {
        Method::Dense => "dense",
        Method::Lexical => "lexical",
    };
    let llm_flag = match llm {
        LlmSwitch::On => "on",
        LlmSwitch::Off => "off",
    };
    let edge = Agent::spawn(&as_strs(&client(&[
        "edge", "--site", "bench", "--bed", "bed-1",
    ])))?;
    let cloud = Agent::spawn(&as_strs(&client(&[
        "cloud",
        "--method",
        method,
        "--llm",
        llm_flag,
        "--timeout-s",
        "60",
    ])))?;
    let session = ZenohArgs::loopback(Mode::Client, std::slice::from_ref(&ep), &[])
        .open()
        .await?;
    let bus = Bus::new(session.clone(), crate::producer("same-bench"));
    for role in [AgentRole::Cloud, AgentRole::Edge] {
        let presence = Presence::watch(&session, role).await?;
        let deadline = Instant::now() + Duration::from_secs(600);
        while !presence.any() {
            anyhow::ensure!(
                Instant::now() < deadline,
                "the {role:?} agent did not come up"
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }
    let probes = bus
        .subscribe::<ProbeInitialization>(&KeyFilter::kind(MessageKind::ProbeInit))
        .await?;
    tokio::time::sleep(Duration::from_secs(1)).await;
    let model = same_edge::body::BodyModel::committed()?;
    let mut run = Run {
        label: format!("{method}, LLM {llm_flag}"),
        e2e_ms: Vec::new(),
        stage_ms: Default::default(),
        cloud_rss_mib: None,
        edge_rss_mib: None,
    };
    for i in 0..args.complaints {
        let route = Route {
            site: "bench".parse()?,
            bed: "bed-1".parse()?,
            session: format!("bench-{llm_flag}-{i}").parse()?,
        };
        let observation = demo::synthetic_observation(&model, bus.envelope(route.clone(), []))?;
        bus.publish(&observation).await?;
        let complaint = Complaint {
            schema_version: SCHEMA_VERSION,
            envelope: bus.envelope(route.clone(), []),
            complaint_id: ComplaintId::random(),
            text: demo::COMPLAINTS[i % 2].to_owned(),
            language: "en".into(),
            sender: Sender {
                role: SenderRole::Triage,
                id: "bench".parse()?,
            },
        };
        let started = Instant::now();
        bus.publish(&complaint).await?;
        let got = tokio::time::timeout(Duration::from_secs(120), async {
            loop {
                match probes.recv().await {
                    Some(p) if p.key.session == route.session => return Some(p.message),
                    Some(_) => continue,
                    None => return None,
                }
            }
        })
        .await
        .map_err(|_| anyhow::anyhow!("complaint {i}: no probe initialization within 120 s"))?
        .ok_or_else(|| anyhow::anyhow!("the subscriber closed"))?;
        run.e2e_ms.push(started.elapsed().as_secs_f64() * 1e3);
        for l in &got.envelope.latencies {
            run.stage_ms
                .entry(l.stage.clone())
                .or_default()
                .push(l.duration_ns as f64 / 1e6);
        }
    }
    run.cloud_rss_mib = cloud.rss_mib();
    run.edge_rss_mib = edge.rss_mib();
    crate::runtime::close(session).await?;
    Ok(run)
}
