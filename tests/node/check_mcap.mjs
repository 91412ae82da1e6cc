// Independent check of an MCAP file with the TypeScript readers Foxglove uses (@mcap/core).
//
// Usage: node check_mcap.mjs FILE.mcap
//
// Prints one JSON object: {indexed: {...}, stream: {...}}. Each part has the schemas (name, encoding), the
// channels (topic, schema name, message encoding), message counts per topic, whether log times are
// non-decreasing in the order the reader yields them (file order for the stream reader), the metadata record
// names, whether every message decodes (json: JSON.parse; protobuf: protobufjs with the FileDescriptorSet of
// its schema record, which is how Foxglove decodes protobuf) and, per topic, the number of samples in the
// decoded vibration blocks. A reader that fails reports {error: "..."} instead, so a truncated file can be
// checked too (the indexed reader needs a footer; the stream reader does not).
import { createReadStream } from "node:fs";
import { open } from "node:fs/promises";

import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { loadDecompressHandlers } from "@mcap/support";
import protobuf from "protobufjs";
import descriptor from "protobufjs/ext/descriptor/index.js";

const textDecoder = new TextDecoder();
const protobufTypes = new Map(); // schema id -> protobufjs Type

function protobufType(schema) {
  let type = protobufTypes.get(schema.id);
  if (!type) {
    const set = descriptor.FileDescriptorSet.decode(schema.data);
    type = protobuf.Root.fromDescriptor(set).lookupType(schema.name);
    protobufTypes.set(schema.id, type);
  }
  return type;
}

// The decoded message (a plain object), or undefined if it does not decode.
function decode(channel, schema, data) {
  try {
    if (channel.messageEncoding === "json") return JSON.parse(textDecoder.decode(data));
    if (channel.messageEncoding === "protobuf" && schema?.encoding === "protobuf") {
      return protobufType(schema).toObject(protobufType(schema).decode(data), { defaults: true });
    }
  } catch {
    return undefined;
  }
  return undefined;
}

function describe(schemasById, channelsById) {
  const schemas = [...schemasById.values()].map((s) => ({ id: s.id, name: s.name, encoding: s.encoding }));
  const channels = [...channelsById.values()].map((c) => ({
    id: c.id,
    topic: c.topic,
    schema: schemasById.get(c.schemaId)?.name ?? null,
    messageEncoding: c.messageEncoding,
  }));
  return { schemas, channels };
}

class MessageTally {
  constructor() {
    this.counts = {};
    this.logTimesNonDecreasing = true;
    this.allDecode = true;
    this.sampleCounts = {};
    this.lastLogTime = -1n;
    this.firstLogTime = null;
    this.lastLogTimeSeen = null;
  }

  add(topic, message, channel, schema) {
    this.counts[topic] = (this.counts[topic] ?? 0) + 1;
    if (message.logTime < this.lastLogTime) this.logTimesNonDecreasing = false;
    this.lastLogTime = message.logTime;
    this.firstLogTime ??= message.logTime;
    this.lastLogTimeSeen = message.logTime;
    const decoded = decode(channel, schema, message.data);
    if (decoded === undefined) this.allDecode = false;
    const samples = decoded?.samples ?? [];
    const samplesF64 = decoded?.samples_f64 ?? decoded?.samplesF64 ?? [];
    if (samples.length + samplesF64.length > 0) {
      this.sampleCounts[topic] = (this.sampleCounts[topic] ?? 0) + samples.length + samplesF64.length;
    }
  }

  result() {
    return {
      messageCounts: this.counts,
      logTimesNonDecreasing: this.logTimesNonDecreasing,
      allMessagesDecode: this.allDecode,
      sampleCounts: this.sampleCounts,
      firstLogTime: this.firstLogTime === null ? null : this.firstLogTime.toString(),
      lastLogTime: this.lastLogTimeSeen === null ? null : this.lastLogTimeSeen.toString(),
    };
  }
}

async function checkIndexed(path, decompressHandlers) {
  const handle = await open(path, "r");
  try {
    const readable = {
      size: async () => BigInt((await handle.stat()).size),
      read: async (offset, size) => {
        const buffer = new Uint8Array(Number(size));
        const { bytesRead } = await handle.read(buffer, 0, Number(size), Number(offset));
        if (bytesRead !== Number(size)) throw new Error(`short read at ${offset}`);
        return buffer;
      },
    };
    const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
    const tally = new MessageTally();
    for await (const message of reader.readMessages({ validateCrcs: true })) {
      const channel = reader.channelsById.get(message.channelId);
      tally.add(channel.topic, message, channel, reader.schemasById.get(channel.schemaId));
    }
    const metadataNames = [];
    for await (const metadata of reader.readMetadata()) metadataNames.push(metadata.name);
    return {
      header: reader.header,
      ...describe(reader.schemasById, reader.channelsById),
      ...tally.result(),
      metadataNames,
      chunkCount: reader.chunkIndexes.length,
      chunkCompression: [...new Set(reader.chunkIndexes.map((c) => c.compression))],
      statisticsMessageCount: reader.statistics ? Number(reader.statistics.messageCount) : null,
    };
  } finally {
    await handle.close();
  }
}

async function checkStream(path, decompressHandlers) {
  const reader = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  const schemasById = new Map();
  const channelsById = new Map();
  const metadataNames = [];
  const tally = new MessageTally();
  for await (const data of createReadStream(path, { highWaterMark: 64 * 1024 })) {
    reader.append(new Uint8Array(data.buffer, data.byteOffset, data.byteLength));
    for (let record; (record = reader.nextRecord()); ) {
      if (record.type === "Schema") schemasById.set(record.id, record);
      else if (record.type === "Channel") channelsById.set(record.id, record);
      else if (record.type === "Metadata") metadataNames.push(record.name);
      else if (record.type === "Message") {
        const channel = channelsById.get(record.channelId);
        tally.add(channel?.topic, record, channel ?? {}, schemasById.get(channel?.schemaId));
      }
    }
  }
  return {
    ...describe(schemasById, channelsById),
    ...tally.result(),
    metadataNames,
    done: reader.done(),
    bytesRemaining: reader.bytesRemaining(),
  };
}

async function attempt(check) {
  try {
    return await check();
  } catch (error) {
    return { error: String(error?.message ?? error) };
  }
}

const path = process.argv[2];
if (!path) {
  console.error("usage: node check_mcap.mjs FILE.mcap");
  process.exit(2);
}
const decompressHandlers = await loadDecompressHandlers();
const result = {
  indexed: await attempt(() => checkIndexed(path, decompressHandlers)),
  stream: await attempt(() => checkStream(path, decompressHandlers)),
};
console.log(JSON.stringify(result, null, 1));
