// MM2S DMA engine (issue 10): one descriptor (a DDR byte address and a byte length) read with AXI4 INCR
// bursts and sent out on an AXI4-Stream, TLAST on the last beat. It feeds gng_loop the epoch's samples
// from the buffer the ARM filled (hw/gng_spec.toml [dma]).
// - Bursts: at most BURST beats, aligned to BURST beats (the first one ends at the next such boundary), so
//   no burst crosses a 4 KB page (BURST * DATA_W / 8 <= 4096 is checked). Up to OUTSTANDING read bursts
//   are in flight; the R channel goes through a two-entry output buffer (the stream's TVALID and TDATA
//   and the R channel's RREADY are registers, so neither side's logic is chained into the other's).
// - Descriptor check at start: the address on a beat boundary, the length a whole number of beats and
//   not zero; else nothing is read, `done` pulses with `err_desc`. A non-OKAY RRESP sets `err_resp`
//   (the data still flows, so the stream keeps its length and TLAST).
// - `cycles` counts the engine's working cycles: one per beat handed to the stream and
//   DMA_MM2S_OVERHEAD (start, done) per descriptor. The cycles spent waiting for the memory (AR and R
//   wait states, latency) or for the stream (TREADY low) are not counted, so the model predicts it.
`timescale 1ns / 1ps
`default_nettype none
`include "gng_spec.vh"

module gng_mm2s #(
    parameter ADDR_W = `GNG_DMA_ADDR_BITS,        // AXI4 address width: 13..64 (a 4 KB page and more)
    parameter DATA_W = `GNG_DMA_DATA_BITS,        // AXI4 data width = stream width: 32 or 64
    parameter LEN_W = `GNG_DMA_LEN_BITS,          // descriptor byte length width: log2(DATA_W / 8) + 9 .. 32 (a 256-beat burst fits)
    parameter BURST = `GNG_DMA_BURST_BEATS,       // beats per burst at most: a power of two, 2..256, BURST * DATA_W / 8 <= 4096
    parameter OUTSTANDING = `GNG_DMA_MAX_OUTSTANDING  // read bursts in flight at most: 1..15
) (
    input  wire                clk,
    input  wire                rst,
    input  wire                start,      // take the descriptor (ignored while busy)
    input  wire [ADDR_W-1:0]   desc_addr,
    input  wire [LEN_W-1:0]    desc_len,
    output reg                 busy,
    output reg                 done,       // one cycle after the last beat left (or the descriptor was refused)
    output reg                 err_desc,   // the last descriptor was refused (held until the next start)
    output reg                 err_resp,   // a read response of the last descriptor was not OKAY
    output reg  [31:0]         cycles,     // working cycles since reset
    // AXI4 read master (one ID: every burst in order)
    output wire [0:0]          m_axi_arid,
    output reg  [ADDR_W-1:0]   m_axi_araddr,
    output reg  [7:0]          m_axi_arlen,
    output wire [2:0]          m_axi_arsize,
    output wire [1:0]          m_axi_arburst,
    output wire [3:0]          m_axi_arcache,
    output wire [2:0]          m_axi_arprot,
    output reg                 m_axi_arvalid,
    input  wire                m_axi_arready,
    /* verilator lint_off UNUSEDSIGNAL */
    input  wire [0:0]          m_axi_rid,
    /* verilator lint_on UNUSEDSIGNAL */
    input  wire [DATA_W-1:0]   m_axi_rdata,
    /* verilator lint_off UNUSEDSIGNAL */  // bit 1 set: SLVERR or DECERR; bit 0 alone (EXOKAY) is fine
    input  wire [1:0]          m_axi_rresp,
    /* verilator lint_on UNUSEDSIGNAL */
    input  wire                m_axi_rlast,
    input  wire                m_axi_rvalid,
    output reg                 m_axi_rready,
    // AXI4-Stream out
    output reg  [DATA_W-1:0]   m_axis_tdata,
    output reg                 m_axis_tvalid,
    output reg                 m_axis_tlast,
    input  wire                m_axis_tready
);
    localparam BYTES = DATA_W / 8;
    localparam BSH = $clog2(BYTES);            // byte address bits inside a beat
    localparam BB = $clog2(BURST);             // beat address bits inside a burst
    localparam BEAT_W = LEN_W - BSH;           // beats of a descriptor
    localparam PAGE = 12;                      // 4 KB: bursts never cross it; the address adder is split there
    localparam OW = $clog2(OUTSTANDING + 1);

    generate
        if (ADDR_W < 13 || ADDR_W > 64) begin : g_bad_addr
            GNG_MM2S_ADDR_W_must_be_13_to_64 bad_parameter();
        end
        if (DATA_W != 32 && DATA_W != 64) begin : g_bad_data
            GNG_MM2S_DATA_W_must_be_32_or_64 bad_parameter();
        end
        if (LEN_W < BSH + 9 || LEN_W > 32) begin : g_bad_len
            GNG_MM2S_LEN_W_must_be_log2_bytes_plus_9_to_32 bad_parameter();
        end
        if (BURST < 2 || BURST > 256 || (BURST & (BURST - 1)) != 0 || BURST * BYTES > 4096) begin : g_bad_burst
            GNG_MM2S_BURST_must_be_a_power_of_two_2_to_256_within_4KB bad_parameter();
        end
        if (OUTSTANDING < 1 || OUTSTANDING > 15) begin : g_bad_outstanding
            GNG_MM2S_OUTSTANDING_must_be_1_to_15 bad_parameter();
        end
    endgenerate

    assign m_axi_arid = 1'b0;
    assign m_axi_arsize = BSH[2:0];
    assign m_axi_arburst = 2'b01;  // INCR
    assign m_axi_arcache = 4'b0011; // normal, non-cacheable, bufferable (the Xilinx DMA's default)
    assign m_axi_arprot = 3'b000;

    // --- address side: one burst computed (A_CALC), then requested (A_ADDR), until every beat is asked for
    localparam [1:0] A_IDLE = 2'd0, A_CALC = 2'd1, A_ADDR = 2'd2, A_HIGH = 2'd3;
    reg [1:0]        a_state;
    reg [BEAT_W-1:0] a_left;              // beats not yet requested
    reg [BB:0]       a_len;               // beats of the burst being requested
    reg [OW-1:0]     in_flight;           // bursts requested whose last beat has not arrived
    reg              page_carry;          // the low 12 bits' sum carried: the upper bits step in A_HIGH
    reg [BEAT_W-1:0] r_left;              // beats still to arrive on R
    wire [BB:0]      to_boundary = BURST[BB:0] - {1'b0, m_axi_araddr[BSH +: BB]};
    wire [BB-1:0]    to_boundary_m1 = ~m_axi_araddr[BSH +: BB];  // BURST - 1 - the beat's place: no adder
    wire             few_left = a_left <= {{(BEAT_W - BB){1'b0}}, to_boundary_m1};
    wire [7:0]       a_left_m1 = a_left[7:0] - 8'd1;
    wire [BB:0]      next_len = few_left ? a_left[BB:0] : to_boundary;
    wire             ar_fire = m_axi_arvalid && m_axi_arready;
    wire             r_fire = m_axi_rvalid && m_axi_rready;
    wire             r_burst_end = r_fire && m_axi_rlast;
    wire [PAGE:0]    low_sum = {1'b0, m_axi_araddr[PAGE-1:0]} + ({{(PAGE - BB){1'b0}}, a_len} << BSH);

    // --- output side: registered stream word plus one skid entry (RREADY is a register)
    reg [DATA_W-1:0] skid_data;
    reg              skid_valid, skid_last;
    wire             out_free = !m_axis_tvalid || m_axis_tready;
    wire             r_last_beat = r_left == 1;
    wire             skid_next = !out_free && (skid_valid || r_fire);  // skid full after this cycle

    always @(posedge clk) begin
        if (rst) begin
            a_state <= A_IDLE;
            busy <= 1'b0;
            done <= 1'b0;
            err_desc <= 1'b0;
            err_resp <= 1'b0;
            cycles <= 32'd0;
            m_axi_araddr <= {ADDR_W{1'b0}};
            m_axi_arlen <= 8'd0;
            m_axi_arvalid <= 1'b0;
            m_axi_rready <= 1'b0;
            m_axis_tdata <= {DATA_W{1'b0}};
            m_axis_tvalid <= 1'b0;
            m_axis_tlast <= 1'b0;
            skid_data <= {DATA_W{1'b0}};
            skid_valid <= 1'b0;
            skid_last <= 1'b0;
            a_left <= {BEAT_W{1'b0}};
            a_len <= {(BB + 1){1'b0}};
            in_flight <= {OW{1'b0}};
            page_carry <= 1'b0;
            r_left <= {BEAT_W{1'b0}};
        end else begin
            done <= 1'b0;
            // the start and done cycles, and every beat handed to the stream
            if ((start && !busy) || done || (m_axis_tvalid && m_axis_tready)) cycles <= cycles + 32'd1;
            if (start && !busy) begin
                busy <= 1'b1;
                err_resp <= 1'b0;
                m_axi_araddr <= desc_addr;
                a_left <= desc_len[LEN_W-1:BSH];
                r_left <= desc_len[LEN_W-1:BSH];
                if (desc_addr[BSH-1:0] != 0 || desc_len[BSH-1:0] != 0 || desc_len[LEN_W-1:BSH] == 0) begin
                    err_desc <= 1'b1;   // refused: nothing read
                    busy <= 1'b0;
                    done <= 1'b1;
                end else begin
                    err_desc <= 1'b0;
                    a_state <= A_CALC;
                end
            end
            case (a_state)
                A_CALC: if (in_flight < OUTSTANDING) begin
                    a_len <= next_len;
                    m_axi_arlen <= few_left ? a_left_m1 : {{(8 - BB){1'b0}}, to_boundary_m1};
                    m_axi_arvalid <= 1'b1;
                    a_state <= A_ADDR;
                end
                A_ADDR: if (ar_fire) begin
                    m_axi_arvalid <= 1'b0;
                    m_axi_araddr[PAGE-1:0] <= low_sum[PAGE-1:0];
                    page_carry <= low_sum[PAGE];
                    a_left <= a_left - {{(BEAT_W - BB - 1){1'b0}}, a_len};
                    a_state <= A_HIGH;
                end
                A_HIGH: begin
                    if (page_carry) m_axi_araddr[ADDR_W-1:PAGE] <= m_axi_araddr[ADDR_W-1:PAGE] + 1'b1;
                    a_state <= a_left == 0 ? A_IDLE : A_CALC;
                end
                default: ;
            endcase
            // bursts in flight: +1 when requested, -1 when their last beat (RLAST) arrives
            if (ar_fire && !r_burst_end) in_flight <= in_flight + 1'b1;
            else if (r_burst_end && !ar_fire) in_flight <= in_flight - 1'b1;
            if (r_fire) begin
                r_left <= r_left - 1'b1;
                if (m_axi_rresp[1]) err_resp <= 1'b1;
            end
            // output buffer: the stream register, refilled from skid or from R when free; a beat that
            // finds it held goes to skid (empty then: RREADY is low while skid is full)
            if (out_free) begin
                m_axis_tvalid <= skid_valid || r_fire;
                m_axis_tdata <= skid_valid ? skid_data : m_axi_rdata;
                m_axis_tlast <= skid_valid ? skid_last : r_last_beat;
                skid_valid <= 1'b0;
            end else if (r_fire) begin
                skid_valid <= 1'b1;
                skid_data <= m_axi_rdata;
                skid_last <= r_last_beat;
            end
            if (busy) m_axi_rready <= !skid_next;
            if (busy && m_axis_tvalid && m_axis_tready && m_axis_tlast) begin
                busy <= 1'b0;
                done <= 1'b1;
                m_axi_rready <= 1'b0;
            end
        end
    end
endmodule
