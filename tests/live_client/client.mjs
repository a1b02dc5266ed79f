// A Foxglove WebSocket client for the live view's tests and measurements (node >= 18).
//
//   node client.mjs --url ws://127.0.0.1:8765 --out got.json --topics /a,/b --per-topic 5
//       connect (both subprotocol names), subscribe to every advertised channel, decode each
//       message with its ros2msg schema (ROS 2 CDR), and write the channels and the first
//       --per-topic decoded messages of every topic to --out once each of --topics has that many
//   node client.mjs --url ws://127.0.0.1:8765 --duration 30 [--stall 2]
//       watch: subscribe to everything for --duration s (SIGTERM ends it too), print messages and
//       bytes per topic; --stall S: stop reading S seconds after the first message (a stalled
//       viewer: the server's outbox for it fills)
//
// Exit 0 when done, 2 when --timeout s passed first (the output is written either way).
import { writeFileSync } from "node:fs";
import { parseArgs } from "node:util";

import rosmsg from "@foxglove/rosmsg";
import rosmsg2 from "@foxglove/rosmsg2-serialization";
import wsProtocol from "@foxglove/ws-protocol";
import WebSocket from "ws";

// CommonJS packages: named exports through their default export.
const { parse } = rosmsg;
const { MessageReader } = rosmsg2;
const { FoxgloveClient } = wsProtocol;

// @foxglove/ws-protocol 0.8 speaks "foxglove.websocket.v1"; the SDK server offers "foxglove.sdk.v1".
const SUBPROTOCOLS = [FoxgloveClient.SUPPORTED_SUBPROTOCOL, "foxglove.sdk.v1"];

const { values: opt } = parseArgs({
  options: {
    url: { type: "string", default: "ws://127.0.0.1:8765" },
    out: { type: "string" },
    topics: { type: "string", default: "" },
    "per-topic": { type: "string", default: "5" },
    duration: { type: "string" },
    stall: { type: "string" },
    timeout: { type: "string", default: "120" },
  },
});
const perTopic = Number(opt["per-topic"]);
const required = opt.topics.split(",").filter((t) => t.length > 0);
const watchS = opt.duration === undefined ? undefined : Number(opt.duration);
const started = Date.now();

const state = {
  subprotocol: null,
  serverInfo: null,
  channels: {}, // topic -> channel as advertised
  counts: {}, // topic -> messages received
  bytes: {}, // topic -> payload bytes received
  decodeErrors: {}, // topic -> first error text
  messages: {}, // topic -> [{logTime, message}]
  statuses: [], // status messages of the server
  resubscribed: {}, // topic -> times a refused subscription was sent again
};
const readers = new Map(); // subscription id -> {topic, reader}
const decoders = new Map(); // channel id -> MessageReader (null: the schema did not parse)

function plain(_key, value) {
  // JSON for what the CDR reader returns: 64-bit integers are BigInt, arrays are typed arrays,
  // and NaN / Infinity have no JSON number.
  if (typeof value === "bigint") return { $bigint: value.toString() };
  if (typeof value === "number" && !Number.isFinite(value)) return { $float: String(value) };
  if (ArrayBuffer.isView(value)) return Array.from(value, (v) => (typeof v === "bigint" ? { $bigint: v.toString() } : v));
  return value;
}

let finished = false;
function finish(code) {
  if (finished) return;
  finished = true;
  if (opt.out) writeFileSync(opt.out, JSON.stringify(state, plain));
  if (watchS !== undefined) {
    const s = (Date.now() - started) / 1000;
    for (const topic of Object.keys(state.counts).sort()) {
      console.log(`${topic}\t${state.counts[topic]} messages\t${state.bytes[topic]} bytes\t${(state.counts[topic] / s).toFixed(1)} /s`);
    }
  }
  process.exit(code);
}

function done() {
  return required.every((t) => (state.messages[t]?.length ?? 0) >= perTopic);
}

function connect() {
  const ws = new WebSocket(opt.url, SUBPROTOCOLS);
  let opened = false;
  ws.on("error", (err) => {
    // The server may not listen yet: try again until the timeout.
    if (!opened && err.code === "ECONNREFUSED") setTimeout(connect, 100);
    else {
      console.error(`websocket error: ${err.message}`);
      finish(3);
    }
  });
  ws.on("open", () => {
    opened = true;
    state.subprotocol = ws.protocol;
  });
  ws.on("close", () => {
    if (opened) finish(done() ? 0 : 4);
  });
  const client = new FoxgloveClient({ ws });
  client.on("serverInfo", (info) => {
    state.serverInfo = info;
  });
  const byId = new Map(); // channel id -> channel
  const subscribe = (ch) => {
    const sub = client.subscribe(ch.id);
    readers.set(sub, { topic: ch.topic, reader: decoders.get(ch.id) });
  };
  client.on("status", (status) => {
    state.statuses.push(status);
    // foxglove-sdk 0.30 sends "advertise" before it files the channel for the client: a
    // subscription that arrives in between is refused with this error. Ask once more.
    const refused = /^Unknown channel ID: (\d+)/.exec(status.message);
    const ch = refused && byId.get(Number(refused[1]));
    if (ch) {
      state.resubscribed[ch.topic] = (state.resubscribed[ch.topic] ?? 0) + 1;
      setTimeout(() => subscribe(ch), 20);
    }
  });
  client.on("advertise", (channels) => {
    for (const ch of channels) {
      byId.set(ch.id, ch);
      state.channels[ch.topic] = ch;
      state.counts[ch.topic] = 0;
      state.bytes[ch.topic] = 0;
      state.messages[ch.topic] = [];
      let reader = null;
      try {
        reader = new MessageReader(parse(ch.schema, { ros2: true }));
      } catch (err) {
        state.decodeErrors[ch.topic] = `schema: ${err.message}`;
      }
      decoders.set(ch.id, reader);
      subscribe(ch);
    }
  });
  let stallTimer = null;
  client.on("message", ({ subscriptionId, timestamp, data }) => {
    if (opt.stall !== undefined && stallTimer === null) {
      stallTimer = setTimeout(() => ws._socket.pause(), 1000 * Number(opt.stall));
    }
    const sub = readers.get(subscriptionId);
    if (sub === undefined) return;
    state.counts[sub.topic] += 1;
    state.bytes[sub.topic] += data.byteLength;
    if (watchS !== undefined || sub.reader === null) return;
    const kept = state.messages[sub.topic];
    if (kept.length < perTopic) {
      try {
        kept.push({ logTime: timestamp.toString(), message: sub.reader.readMessage(data) });
      } catch (err) {
        state.decodeErrors[sub.topic] ??= err.message;
      }
      if (done()) finish(0);
    }
  });
}

setTimeout(() => finish(watchS === undefined ? 2 : 0), 1000 * (watchS ?? Number(opt.timeout)));
process.on("SIGTERM", () => finish(watchS === undefined ? 2 : 0));
connect();
