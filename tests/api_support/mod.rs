//! The real server on a random loopback port, in-process, and the requests tests send it.
#![allow(dead_code)]

use std::net::SocketAddr;
use std::time::Duration;

use futures_util::{SinkExt, StreamExt};
use gncvt::api::Config;
use reqwest::StatusCode;
use reqwest::header::HeaderMap;
use serde_json::{Value, json};
use tokio_tungstenite::tungstenite::Message;

pub const SIMULATIONS: &str = "/api/v1/simulations";
pub const FITS: &str = "/api/v1/fits";
pub const BATCHES: &str = "/api/v1/batches";

pub struct Server {
    pub addr: SocketAddr,
    client: reqwest::Client,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
}

impl Server {
    pub async fn start(config: Config) -> Server {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        tokio::spawn(gncvt::api::serve_on(listener, config, async move {
            let _ = rx.await;
        }));
        let client = reqwest::Client::builder()
            .timeout(Duration::from_secs(120))
            .build()
            .unwrap();
        Server {
            addr,
            client,
            stop: Some(tx),
        }
    }

    pub fn url(&self, path: &str) -> String {
        format!("http://{}{path}", self.addr)
    }

    pub fn ws_url(&self) -> String {
        format!("ws://{}/api/v1/simulations/live", self.addr)
    }

    /// A request the helpers below do not cover; the caller sends it.
    pub fn request(&self, method: reqwest::Method, path: &str) -> reqwest::RequestBuilder {
        self.client.request(method, self.url(path))
    }

    pub async fn get(&self, path: &str) -> Response {
        send(self.client.get(self.url(path))).await
    }

    pub async fn get_defaults(&self) -> Value {
        self.get("/api/v1/defaults").await.json().await
    }

    /// The served OpenAPI document, as the bytes the server sent.
    pub async fn get_spec(&self) -> String {
        self.get("/openapi.json").await.text().await
    }

    pub async fn post_simulation(&self, request: &Value) -> Response {
        self.post_simulation_with(request, &[]).await
    }

    /// A simulation request with extra headers (`accept`, `accept-encoding`).
    pub async fn post_simulation_with(
        &self,
        request: &Value,
        headers: &[(&str, &str)],
    ) -> Response {
        let mut req = self.client.post(self.url(SIMULATIONS)).json(request);
        for (name, value) in headers {
            req = req.header(*name, *value);
        }
        send(req).await
    }

    /// `body` sent as it is, under the content type given.
    pub async fn post_raw(
        &self,
        path: &str,
        content_type: &str,
        body: impl Into<String>,
    ) -> Response {
        let req = self
            .client
            .post(self.url(path))
            .header("content-type", content_type)
            .body(body.into());
        send(req).await
    }

    /// Measurements as CSV, fitted with `model` (`?model=`).
    pub async fn post_fit_csv(&self, csv: &str, model: &str) -> Response {
        self.post_raw(&format!("{FITS}?model={model}"), "text/csv", csv)
            .await
    }

    pub async fn post_fit_json(&self, body: &Value) -> Response {
        send(self.client.post(self.url(FITS)).json(body)).await
    }

    /// The JSON form with a `?model=` as well.
    pub async fn post_fit_json_with_model(&self, body: &Value, model: &str) -> Response {
        let url = self.url(&format!("{FITS}?model={model}"));
        send(self.client.post(url).json(body)).await
    }

    pub async fn post_batch(&self, body: &Value) -> Response {
        send(self.client.post(self.url(BATCHES)).json(body)).await
    }

    /// A batch queued (202), by its `Location`; `body` as text, since the order of `vary`
    /// (the grid's axes) is the order written.
    pub async fn start_batch(&self, body: &str) -> String {
        let r = self.post_raw(BATCHES, "application/json", body).await;
        assert_eq!(r.status(), 202);
        let location = r.headers()["location"].to_str().unwrap().to_string();
        let status = r.json().await;
        assert_eq!(
            location,
            format!("{BATCHES}/{}", status["id"].as_str().unwrap())
        );
        location
    }

    pub async fn delete(&self, path: &str) -> Response {
        send(self.client.delete(self.url(path))).await
    }

    /// The batch's status once it is no longer queued or running (panics after `timeout`).
    pub async fn wait_batch(&self, location: &str, timeout: Duration) -> Value {
        let until = std::time::Instant::now() + timeout;
        loop {
            let status = self.get(location).await.json().await;
            if !["queued", "running"].contains(&status["state"].as_str().unwrap()) {
                return status;
            }
            assert!(std::time::Instant::now() < until, "batch still {status}");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// A server that takes one live run, with that run going (`paper_fig8` at real
    /// time) on the returned socket, its first message read.
    pub async fn with_its_one_live_run_going() -> (Server, Live) {
        let s = Server::start(Config {
            max_live_runs: 1,
            ..Config::default()
        })
        .await;
        let mut first = s.live().await;
        first
            .send(json!({"type": "start", "request": {"scenario": "paper_fig8"}, "pace": 1.0}))
            .await;
        let m = first.next().await;
        assert_ne!(m["type"], "error", "{m}");
        (s, first)
    }

    /// A WebSocket connected to the live-run route.
    pub async fn live(&self) -> Live {
        Live(
            tokio_tungstenite::connect_async(self.ws_url())
                .await
                .unwrap()
                .0,
        )
    }

    pub fn shutdown(&mut self) {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.shutdown();
    }
}

async fn send(req: reqwest::RequestBuilder) -> Response {
    Response(req.send().await.expect("the server answers"))
}

/// An HTTP answer whose body readers panic instead of returning errors.
pub struct Response(reqwest::Response);

impl From<reqwest::Response> for Response {
    fn from(r: reqwest::Response) -> Self {
        Response(r)
    }
}

impl Response {
    pub fn status(&self) -> StatusCode {
        self.0.status()
    }

    pub fn headers(&self) -> &HeaderMap {
        self.0.headers()
    }

    pub fn content_type(&self) -> &str {
        self.headers()["content-type"].to_str().unwrap()
    }

    pub async fn text(self) -> String {
        self.0.text().await.unwrap()
    }

    pub async fn bytes(self) -> Vec<u8> {
        self.0.bytes().await.unwrap().to_vec()
    }

    pub async fn json(self) -> Value {
        let text = self.text().await;
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("not JSON ({e}): {text}"))
    }

    /// The `error` object of an error answer, after checking its status and that it carries a
    /// code and a message.
    pub async fn error(self, status: StatusCode) -> Value {
        assert_eq!(self.status(), status);
        let body = self.json().await;
        assert!(
            body["error"]["code"].is_string() && body["error"]["message"].is_string(),
            "{body}"
        );
        body["error"].clone()
    }
}

/// A live run's WebSocket.
pub struct Live(
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>,
);

impl Live {
    pub async fn send(&mut self, message: Value) {
        self.send_text(&message.to_string()).await;
    }

    pub async fn send_text(&mut self, text: &str) {
        self.0.send(Message::Text(text.into())).await.unwrap();
    }

    /// The next text message, as JSON; other messages are skipped. At most a minute each.
    pub async fn next(&mut self) -> Value {
        loop {
            if let Message::Text(t) = self
                .message_within(Duration::from_secs(60))
                .await
                .expect("a message within a minute")
            {
                return serde_json::from_str(&t).unwrap();
            }
        }
    }

    /// Whether no message at all arrives within `wait`.
    pub async fn silent_for(&mut self, wait: Duration) -> bool {
        self.message_within(wait).await.is_none()
    }

    /// The next message of any kind, or `None` after `wait`; panics if the socket ends.
    async fn message_within(&mut self, wait: Duration) -> Option<Message> {
        let next = tokio::time::timeout(wait, self.0.next()).await.ok()?;
        Some(next.expect("the socket is open").unwrap())
    }

    /// Closes the socket with the closing handshake.
    pub async fn close(mut self) {
        self.0.close(None).await.unwrap();
    }

    /// Every text message (as JSON) until the server's Close, and that Close's code; `None`
    /// for the code when the connection ended without a Close frame (1006). At most `wait`.
    pub async fn until_close(&mut self, wait: Duration) -> (Vec<Value>, Option<u16>) {
        let mut texts = Vec::new();
        let deadline = tokio::time::Instant::now() + wait;
        loop {
            let next = tokio::time::timeout_at(deadline, self.0.next())
                .await
                .expect("the server closes the socket in time");
            match next {
                Some(Ok(Message::Text(t))) => texts.push(serde_json::from_str(&t).unwrap()),
                Some(Ok(Message::Close(frame))) => {
                    // Read on until the end so the reply to the Close goes out.
                    let _ = tokio::time::timeout(Duration::from_secs(2), async {
                        while let Some(Ok(_)) = self.0.next().await {}
                    })
                    .await;
                    return (texts, frame.map(|f| u16::from(f.code)));
                }
                Some(Ok(_)) => {}
                Some(Err(_)) | None => return (texts, None),
            }
        }
    }
}

/// Resident memory of this process (the in-process server's), in MB.
pub fn rss_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(0.0, |kb| kb / 1024.0)
}

/// A raw TCP connection to the server, for clients that misbehave below HTTP.
pub async fn raw(addr: SocketAddr) -> tokio::net::TcpStream {
    tokio::net::TcpStream::connect(addr).await.unwrap()
}

/// A raw TCP connection with a small fixed receive buffer (no autotuning), so that the
/// kernel cannot take a large answer on behalf of a client that does not read.
pub async fn raw_small_window(addr: SocketAddr) -> tokio::net::TcpStream {
    let socket = tokio::net::TcpSocket::new_v4().unwrap();
    socket.set_recv_buffer_size(64 * 1024).unwrap();
    socket.connect(addr).await.unwrap()
}

/// Whether the server closes `stream` within `wait` (reads and drops what it sends first).
pub async fn closed_within(stream: &mut tokio::net::TcpStream, wait: Duration) -> bool {
    use tokio::io::AsyncReadExt;
    let mut buf = vec![0u8; 64 * 1024];
    let deadline = tokio::time::Instant::now() + wait;
    loop {
        match tokio::time::timeout_at(deadline, stream.read(&mut buf)).await {
            Err(_) => return false,
            Ok(Ok(0)) | Ok(Err(_)) => return true,
            Ok(Ok(_)) => {}
        }
    }
}

/// A result document without its wall-clock figure, which differs run to run.
pub fn without_wall_time(mut v: serde_json::Value) -> serde_json::Value {
    if let Some(d) = v.get_mut("diagnostics").and_then(|d| d.as_object_mut()) {
        d.remove("wall_time_s");
    }
    v
}
