// Cross-checks a kwsim MCAP file with the standard Node.js readers (@mcap/core and
// the OMG IDL decoder Foxglove uses) and prints one JSON object to stdout.
//
//   node mcap_check.mjs FILE            indexed read (McapIndexedReader, CRCs validated)
//   node mcap_check.mjs FILE --stream   stream read of the whole file's bytes (unfinished files)
//   node mcap_check.mjs --parse-idl F   lists the structs parseIDL understood in IDL file F
//
// Exit status: 0 when the file was read (a stream that ran out of data still exits 0 and
// says so in "stream"), 1 on any error (printed as {"error": ...} on stdout).
import { readFile, open } from "node:fs/promises";

import { parseIDL } from "@foxglove/omgidl-parser";
import { MessageReader } from "@foxglove/omgidl-serialization";
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { FileHandleReadable } from "@mcap/nodejs";
import { decompress as zstdDecompress } from "fzstd";

// Byte arrays longer than this are reported by their length only.
const kMaxListedBytes = 64;

const decompressHandlers = {
  zstd: (buffer, decompressedSize) => {
    const out = zstdDecompress(buffer, new Uint8Array(Number(decompressedSize)));
    if (out.length !== Number(decompressedSize)) {
      throw new Error(`zstd gave ${out.length} bytes, chunk says ${decompressedSize}`);
    }
    return out;
  },
};

// JSON-safe copy: bigint -> string, typed arrays -> arrays (long byte arrays -> their length).
function plain(value) {
  if (typeof value === "bigint") return value.toString();
  if (ArrayBuffer.isView(value)) {
    if (value instanceof Uint8Array && value.length > kMaxListedBytes) return { byteLength: value.length };
    return Array.from(value, plain);
  }
  if (Array.isArray(value)) return value.map(plain);
  if (value instanceof Map) return Object.fromEntries([...value].map(([k, v]) => [String(k), plain(v)]));
  if (value && typeof value === "object") {
    return Object.fromEntries(Object.entries(value).map(([k, v]) => [k, plain(v)]));
  }
  return value;
}

// A decoder per channel from the schema text in the file (omgidl only; others give null).
function makeDecoders(schemasById, channelsById) {
  const decoders = new Map();
  for (const [id, channel] of channelsById) {
    const schema = schemasById.get(channel.schemaId);
    if (!schema || schema.encoding !== "omgidl" || channel.messageEncoding !== "cdr") {
      decoders.set(id, null);
      continue;
    }
    const text = new TextDecoder().decode(schema.data);
    const reader = new MessageReader(schema.name, parseIDL(text));
    decoders.set(id, (data) => plain(reader.readMessage(data)));
  }
  return decoders;
}

function describeChannels(channelsById) {
  return [...channelsById.values()]
    .sort((a, b) => a.id - b.id)
    .map((c) => ({
      id: c.id,
      topic: c.topic,
      schemaId: c.schemaId,
      messageEncoding: c.messageEncoding,
      metadata: Object.fromEntries(c.metadata),
    }));
}

function describeSchemas(schemasById) {
  return [...schemasById.values()]
    .sort((a, b) => a.id - b.id)
    .map((s) => ({ id: s.id, name: s.name, encoding: s.encoding }));
}

function messageSummary(message, decoders) {
  const decode = decoders.get(message.channelId);
  return {
    sequence: message.sequence,
    logTime: message.logTime.toString(),
    publishTime: message.publishTime.toString(),
    bytes: message.data.length,
    decoded: decode ? decode(message.data) : null,
  };
}

// Per topic: count, first and last message (first and last in reading order).
function collectTopics(messages, channelsById, decoders) {
  const topics = {};
  for (const m of messages) {
    const topic = channelsById.get(m.channelId)?.topic ?? `#${m.channelId}`;
    const t = (topics[topic] ??= { count: 0, first: null, last: null });
    t.count += 1;
    if (t.first === null) t.first = m;
    t.last = m;
  }
  for (const t of Object.values(topics)) {
    t.first = messageSummary(t.first, decoders);
    t.last = messageSummary(t.last, decoders);
  }
  return topics;
}

async function indexed(file) {
  const handle = await open(file, "r");
  try {
    const reader = await McapIndexedReader.Initialize({
      readable: new FileHandleReadable(handle),
      decompressHandlers,
    });
    const decoders = makeDecoders(reader.schemasById, reader.channelsById);
    const messages = [];
    for await (const m of reader.readMessages({ validateCrcs: true })) messages.push(m);

    const metadata = [];
    for await (const m of reader.readMetadata()) metadata.push({ name: m.name, metadata: Object.fromEntries(m.metadata) });

    // Seek check: from the log time in the middle of the file to its end.
    const stats = reader.statistics;
    let seek = null;
    if (stats && stats.messageCount > 0n) {
      const startTime = (stats.messageStartTime + stats.messageEndTime) / 2n;
      let count = 0;
      for await (const m of reader.readMessages({ startTime, validateCrcs: true })) {
        if (m.logTime < startTime) throw new Error(`seek returned log time ${m.logTime} < ${startTime}`);
        count += 1;
      }
      seek = { startTime: startTime.toString(), count };
    }
    return {
      mode: "indexed",
      header: { profile: reader.header.profile, library: reader.header.library },
      schemas: describeSchemas(reader.schemasById),
      channels: describeChannels(reader.channelsById),
      statistics: stats ? plain({ ...stats, channelMessageCounts: stats.channelMessageCounts }) : null,
      chunkCount: reader.chunkIndexes.length,
      dataSectionCrc: reader.dataSectionCrc ?? 0,
      metadata,
      topics: collectTopics(messages, reader.channelsById, decoders),
      seek,
    };
  } finally {
    await handle.close();
  }
}

async function stream(file) {
  const bytes = await readFile(file);
  const reader = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  reader.append(bytes);
  const schemasById = new Map();
  const channelsById = new Map();
  const messages = [];
  const metadata = [];
  let header = null;
  let error = null;
  let statistics = null;
  try {
    for (let record; (record = reader.nextRecord()); ) {
      switch (record.type) {
        case "Header": header = { profile: record.profile, library: record.library }; break;
        case "Schema": schemasById.set(record.id, record); break;
        case "Channel": channelsById.set(record.id, record); break;
        case "Message": messages.push(record); break;
        case "Metadata": metadata.push({ name: record.name, metadata: Object.fromEntries(record.metadata) }); break;
        case "Statistics": statistics = plain(record); delete statistics.type; break;
        default: break;
      }
    }
  } catch (e) {
    error = String(e?.message ?? e);
  }
  const decoders = makeDecoders(schemasById, channelsById);
  return {
    mode: "stream",
    header,
    schemas: describeSchemas(schemasById),
    channels: describeChannels(channelsById),
    statistics,
    metadata,
    topics: collectTopics(messages, channelsById, decoders),
    stream: {
      messages: messages.length,
      endedCleanly: reader.done(),
      bytesRemaining: reader.bytesRemaining(),
      error,
    },
  };
}

// Lists what parseIDL understood: structs with their fields (type, array/sequence bounds),
// enums (as modules of constants) and constants.
async function parseIdlFile(file) {
  const text = await readFile(file, "utf8");
  const defs = parseIDL(text);
  const structs = [];
  const modules = [];
  for (const d of defs) {
    if (d.aggregatedKind === "struct") {
      structs.push({
        name: d.name,
        annotations: Object.keys(d.annotations ?? {}),
        fields: d.definitions.map((f) => ({
          name: f.name,
          type: f.type,
          ...(f.isComplex ? { complex: true } : {}),
          ...(f.isArray ? { array: true } : {}),
          ...(f.arrayLengths ? { arrayLengths: f.arrayLengths } : {}),
          ...(f.arrayUpperBound !== undefined ? { arrayUpperBound: f.arrayUpperBound } : {}),
          ...(f.upperBound !== undefined ? { upperBound: f.upperBound } : {}),
          ...(f.enumType ? { enumType: f.enumType } : {}),
        })),
      });
    } else {
      modules.push({ name: d.name, kind: d.aggregatedKind, constants: (d.definitions ?? []).length });
    }
  }
  // Every struct must also be decodable as a root (MessageReader resolves its field types).
  const unreadable = [];
  for (const s of structs) {
    try {
      new MessageReader(s.name, defs);
    } catch (e) {
      unreadable.push({ name: s.name, error: String(e?.message ?? e) });
    }
  }
  return { mode: "parse-idl", file, structCount: structs.length, structs, modules, unreadable };
}

async function main(argv) {
  if (argv[0] === "--parse-idl" && argv.length === 2) return parseIdlFile(argv[1]);
  if (argv.length === 1) return indexed(argv[0]);
  if (argv.length === 2 && argv[1] === "--stream") return stream(argv[0]);
  throw new Error("usage: node mcap_check.mjs FILE [--stream] | --parse-idl IDL_FILE");
}

main(process.argv.slice(2)).then(
  (result) => {
    process.stdout.write(JSON.stringify(result, null, 1) + "\n");
  },
  (e) => {
    process.stdout.write(JSON.stringify({ error: String(e?.stack ?? e) }) + "\n");
    process.exitCode = 1;
  },
);
