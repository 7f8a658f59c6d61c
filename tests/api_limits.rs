//! Clients that are slow or idle (issue 13): connections are given back and idle sockets
//! reaped, under the header, idle and live-start timeouts and the connection cap.

mod api_support;

use std::time::Duration;

use api_support::{Server, closed_within, raw};
use gncvt::api::Config;
use serde_json::json;
use tokio::io::AsyncWriteExt;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn slow_headers_silent_and_idle_connections_are_closed() {
    let s = Server::start(Config {
        header_read_timeout: Duration::from_millis(500),
        idle_timeout: Duration::from_millis(1500),
        ..Config::default()
    })
    .await;
    // Headers that never end: closed after the header timeout.
    let mut partial = raw(s.addr).await;
    partial
        .write_all(b"GET /api/v1/health HTTP/1.1\r\nHost: t\r\n")
        .await
        .unwrap();
    assert!(
        closed_within(&mut partial, Duration::from_secs(3)).await,
        "partial headers still open"
    );
    // A connection that says nothing: closed after the idle timeout.
    let mut silent = raw(s.addr).await;
    assert!(
        closed_within(&mut silent, Duration::from_secs(4)).await,
        "a silent connection is still open"
    );
    // A keep-alive connection after its answer: idle, not under the header timeout.
    let mut kept = raw(s.addr).await;
    kept.write_all(b"GET /api/v1/health HTTP/1.1\r\nHost: t\r\n\r\n")
        .await
        .unwrap();
    assert!(
        !closed_within(&mut kept, Duration::from_millis(900)).await,
        "a keep-alive connection was closed by the header timeout"
    );
    assert!(
        closed_within(&mut kept, Duration::from_secs(4)).await,
        "an idle keep-alive connection is still open"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_connection_cap_holds_and_frees_when_idle_sockets_are_reaped() {
    let s = Server::start(Config {
        max_connections: 4,
        idle_timeout: Duration::from_millis(800),
        ..Config::default()
    })
    .await;
    let mut idle = Vec::new();
    for _ in 0..4 {
        idle.push(raw(s.addr).await);
    }
    tokio::time::sleep(Duration::from_millis(100)).await;
    // The fifth waits in the backlog until an idle one is reaped, then is answered.
    let health = s
        .request(reqwest::Method::GET, "/api/v1/health")
        .timeout(Duration::from_secs(10))
        .send()
        .await
        .expect("answered once the idle connections are reaped");
    assert_eq!(health.status(), 200);
    for c in &mut idle {
        assert!(closed_within(c, Duration::from_secs(3)).await);
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_websocket_that_never_starts_is_closed_and_counts_against_the_cap() {
    let s = Server::start(Config {
        live_start_timeout: Duration::from_millis(500),
        max_live_runs: 1,
        ..Config::default()
    })
    .await;
    let mut idle = s.live().await;
    // The idle socket holds the only slot.
    let mut second = s.live().await;
    second
        .send(json!({"type": "start", "request": {"scenario": "paper_fig8"}}))
        .await;
    let (msgs, code) = second.until_close(Duration::from_secs(5)).await;
    assert_eq!(msgs[0]["error"]["code"], "too_many_live_runs", "{msgs:?}");
    assert_eq!(code, Some(1013));
    // Without `start`, closed with an error message and 1008.
    let (msgs, code) = idle.until_close(Duration::from_secs(5)).await;
    assert_eq!(msgs[0]["error"]["field"], "type", "{msgs:?}");
    assert_eq!(code, Some(1008));
    // The slot is free again.
    let mut third = s.live().await;
    third
        .send(json!({"type": "start", "request": {"scenario": "paper_fig8", "t_end_s": 1}}))
        .await;
    let (msgs, code) = third.until_close(Duration::from_secs(60)).await;
    assert_eq!(msgs.last().unwrap()["type"], "done");
    assert_eq!(code, Some(1000));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_websocket_over_the_live_cap_is_refused_right_after_the_handshake() {
    // The start timeout stays at its default (5 s): a refusal that waited for the client's
    // first message, or for that timeout, would come far later than the one asserted.
    let (s, first) = Server::with_its_one_live_run_going().await;
    let opened = std::time::Instant::now();
    // The second socket sends nothing: it is refused all the same.
    let mut second = s.live().await;
    let (msgs, code) = second.until_close(Duration::from_secs(3)).await;
    assert_eq!(msgs.len(), 1, "{msgs:?}");
    assert_eq!(msgs[0]["error"]["code"], "too_many_live_runs", "{msgs:?}");
    assert_eq!(code, Some(1013));
    assert!(
        opened.elapsed() < Duration::from_secs(1),
        "refused after {:?}",
        opened.elapsed()
    );
    first.close().await;
}
