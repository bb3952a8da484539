// S2MM DMA engine (issue 10): an AXI4-Stream frame (up to TLAST) written to DDR with AXI4 INCR bursts
// from one descriptor (a byte address and the buffer's size in bytes); it takes gng_loop's node and edge
// tables to the buffer the ARM reads after the epoch (hw/gng_spec.toml [dma]).
// - The stream goes into a FIFO of FIFO_BURSTS bursts (LUT RAM); a burst is issued when its beats are all
//   there (BURST beats, or the frame's rest after TLAST), so AWVALID and WVALID rise together and neither
//   waits for the other's ready (a slave may wait for both valids before either ready). Bursts are at
//   most BURST beats and aligned to BURST beats, so none crosses a 4 KB page.
// - TREADY is a register (from the FIFO's fill after this cycle), so the stream source's logic is not
//   chained into the FIFO's. After TLAST no beat is taken until the next start.
// - A frame longer than the buffer: the beats beyond it are taken and dropped, `err_overflow` is set;
//   `bytes` counts what was written. A non-OKAY BRESP sets `err_resp`. A descriptor whose address is not
//   on a beat boundary, or whose length is 0 or not whole beats, is refused: `done` with `err_desc`, no
//   beat taken. `done` pulses once every burst's write response has come back.
// - `cycles` counts the working cycles: one per beat written or dropped, DMA_S2MM_BURST_CYCLES per burst
//   (its bound computed, its issue), and DMA_S2MM_OVERHEAD per descriptor (start, the bound computed
//   after the last burst, done); refused: start and done. Waiting for beats, AWREADY, WREADY or BVALID is not counted.
`timescale 1ns / 1ps
`default_nettype none
`include "gng_spec.vh"

module gng_s2mm #(
    parameter ADDR_W = `GNG_DMA_ADDR_BITS,        // AXI4 address width: 13..64
    parameter DATA_W = `GNG_DMA_DATA_BITS,        // AXI4 data width = stream width: 32 or 64
    parameter LEN_W = `GNG_DMA_LEN_BITS,          // descriptor byte length width: log2(DATA_W / 8) + 9 .. 32 (a 256-beat burst fits)
    parameter BURST = `GNG_DMA_BURST_BEATS,       // beats per burst at most: a power of two, 2..256, BURST * DATA_W / 8 <= 4096
    parameter FIFO_BURSTS = `GNG_DMA_FIFO_BURSTS  // FIFO depth in bursts: 1, 2 or 4
) (
    input  wire                clk,
    input  wire                rst,
    input  wire                start,      // take the descriptor (ignored while busy)
    input  wire [ADDR_W-1:0]   desc_addr,
    input  wire [LEN_W-1:0]    desc_len,
    output reg                 busy,
    output reg                 done,       // one cycle after the last write response (or the refusal)
    output reg                 err_desc,   // held until the next start
    output reg                 err_resp,
    output reg                 err_overflow,
    output reg  [LEN_W-1:0]    bytes,      // bytes written by the last descriptor
    output reg  [31:0]         cycles,     // working cycles since reset
    // AXI4-Stream in
    input  wire [DATA_W-1:0]   s_axis_tdata,
    input  wire                s_axis_tvalid,
    input  wire                s_axis_tlast,
    output reg                 s_axis_tready,
    // AXI4 write master (one ID)
    output wire [0:0]          m_axi_awid,
    output reg  [ADDR_W-1:0]   m_axi_awaddr,
    output reg  [7:0]          m_axi_awlen,
    output wire [2:0]          m_axi_awsize,
    output wire [1:0]          m_axi_awburst,
    output wire [3:0]          m_axi_awcache,
    output wire [2:0]          m_axi_awprot,
    output reg                 m_axi_awvalid,
    input  wire                m_axi_awready,
    output wire [DATA_W-1:0]   m_axi_wdata,
    output wire [DATA_W/8-1:0] m_axi_wstrb,
    output wire                m_axi_wlast,
    output reg                 m_axi_wvalid,
    input  wire                m_axi_wready,
    /* verilator lint_off UNUSEDSIGNAL */  // bresp bit 1 set: SLVERR or DECERR
    input  wire [0:0]          m_axi_bid,
    input  wire [1:0]          m_axi_bresp,
    /* verilator lint_on UNUSEDSIGNAL */
    input  wire                m_axi_bvalid,
    output wire                m_axi_bready
);
    localparam BYTES = DATA_W / 8;
    localparam BSH = $clog2(BYTES);
    localparam BB = $clog2(BURST);
    localparam BEAT_W = LEN_W - BSH;
    localparam PAGE = 12;
    localparam DEPTH = FIFO_BURSTS * BURST;
    localparam PW = $clog2(DEPTH);
    localparam CW = PW + 1;                    // FIFO fill 0..DEPTH

    generate
        if (ADDR_W < 13 || ADDR_W > 64) begin : g_bad_addr
            GNG_S2MM_ADDR_W_must_be_13_to_64 bad_parameter();
        end
        if (DATA_W != 32 && DATA_W != 64) begin : g_bad_data
            GNG_S2MM_DATA_W_must_be_32_or_64 bad_parameter();
        end
        if (LEN_W < BSH + 9 || LEN_W > 32) begin : g_bad_len
            GNG_S2MM_LEN_W_must_be_log2_bytes_plus_9_to_32 bad_parameter();
        end
        if (BURST < 2 || BURST > 256 || (BURST & (BURST - 1)) != 0 || BURST * BYTES > 4096) begin : g_bad_burst
            GNG_S2MM_BURST_must_be_a_power_of_two_2_to_256_within_4KB bad_parameter();
        end
        if (FIFO_BURSTS != 1 && FIFO_BURSTS != 2 && FIFO_BURSTS != 4) begin : g_bad_fifo
            GNG_S2MM_FIFO_BURSTS_must_be_1_2_or_4 bad_parameter();
        end
    endgenerate

    assign m_axi_awid = 1'b0;
    assign m_axi_awsize = BSH[2:0];
    assign m_axi_awburst = 2'b01;   // INCR
    assign m_axi_awcache = 4'b0011;
    assign m_axi_awprot = 3'b000;
    assign m_axi_wstrb = {BYTES{1'b1}};
    assign m_axi_bready = 1'b1;

    // --- the FIFO (LUT RAM, read asynchronously at its head)
    reg [DATA_W-1:0] mem [0:DEPTH-1];
    reg [PW-1:0]     wr_ptr, rd_ptr;
    reg [CW-1:0]     fill;
    reg              got_last;            // TLAST taken: the frame is all in the FIFO or written
    wire             push = s_axis_tvalid && s_axis_tready;
    wire             w_fire = m_axi_wvalid && m_axi_wready;
    reg              drop;                // popping beats beyond the buffer
    wire             pop = w_fire || (drop && fill != 0);
    wire [CW-1:0]    fill_next = fill + {{PW{1'b0}}, push} - {{PW{1'b0}}, pop};
    // fill_next == 0 and fill_next == DEPTH without fill_next's carry chain (the FSM's and TREADY's paths
    // would otherwise hold the pop logic, the adder and the compare in one cycle: 11 cells in gng_soc)
    wire             empty_next = (push == pop) ? (fill == 0) : (pop && fill == 1);
    wire             full_next = (push == pop) ? (fill == DEPTH[CW-1:0]) : (push && fill == DEPTH[CW-1:0] - 1'b1);
    assign m_axi_wdata = mem[rd_ptr];

    always @(posedge clk) begin
        if (push) mem[wr_ptr] <= s_axis_tdata;
    end

    // --- the burst former
    localparam [2:0] F_IDLE = 3'd0, F_CALC = 3'd1, F_WAIT = 3'd2, F_XFER = 3'd3, F_DROP = 3'd4, F_FINISH = 3'd5;
    reg [2:0]        f_state;
    reg [BEAT_W-1:0] space;               // beats of the buffer not yet given to a burst
    reg [BB:0]       bound;               // beats of the next burst when the frame goes on
    reg [BB:0]       w_left;              // beats of the current burst still to write
    reg              page_carry;
    reg [BB:0]       m_axi_awlen_beats;   // the current burst's beats (AWLEN + 1)
    reg [15:0]       b_wait;              // bursts whose write response has not come back
    wire [BB:0]      to_boundary = BURST[BB:0] - {1'b0, m_axi_awaddr[BSH +: BB]};
    wire             space_short = space <= {{(BEAT_W - BB){1'b0}}, ~m_axi_awaddr[BSH +: BB]};  // < to_boundary
    wire             aw_fire = m_axi_awvalid && m_axi_awready;
    wire             b_fire = m_axi_bvalid && m_axi_bready;
    wire             enough = fill >= {{(CW - BB - 1){1'b0}}, bound};  // CW >= BB + 1 as DEPTH >= BURST
    wire [BB:0]      issue_len = enough ? bound : fill[BB:0];         // the frame's rest when short
    /* verilator lint_off UNUSEDSIGNAL */  // bit 8: a 256-beat burst, whose AWLEN 255 is len9[7:0] - 1
    wire [8:0]       len9 = {{(8 - BB){1'b0}}, issue_len};
    /* verilator lint_on UNUSEDSIGNAL */
    wire [PAGE:0]    low_sum = {1'b0, m_axi_awaddr[PAGE-1:0]} + ({{(PAGE - BB){1'b0}}, m_axi_awlen_beats} << BSH);
    assign m_axi_wlast = w_left == 1;

    always @(posedge clk) begin
        if (rst) begin
            busy <= 1'b0;
            done <= 1'b0;
            err_desc <= 1'b0;
            err_resp <= 1'b0;
            err_overflow <= 1'b0;
            bytes <= {LEN_W{1'b0}};
            cycles <= 32'd0;
            s_axis_tready <= 1'b0;
            m_axi_awaddr <= {ADDR_W{1'b0}};
            m_axi_awlen <= 8'd0;
            m_axi_awvalid <= 1'b0;
            m_axi_wvalid <= 1'b0;
            wr_ptr <= {PW{1'b0}};
            rd_ptr <= {PW{1'b0}};
            fill <= {CW{1'b0}};
            got_last <= 1'b0;
            drop <= 1'b0;
            f_state <= F_IDLE;
            space <= {BEAT_W{1'b0}};
            bound <= {(BB + 1){1'b0}};
            w_left <= {(BB + 1){1'b0}};
            page_carry <= 1'b0;
            b_wait <= 16'd0;
            m_axi_awlen_beats <= {(BB + 1){1'b0}};
        end else begin
            done <= 1'b0;
            if ((start && !busy) || done || f_state == F_CALC || pop
                || (f_state == F_WAIT && (enough || (got_last && fill != 0))))
                cycles <= cycles + 32'd1;
            // FIFO and stream side
            if (push) wr_ptr <= wr_ptr + 1'b1;
            if (pop) rd_ptr <= rd_ptr + 1'b1;
            fill <= fill_next;
            if (push && s_axis_tlast) got_last <= 1'b1;
            s_axis_tready <= busy && !got_last && !(push && s_axis_tlast) && !full_next;
            // write responses
            if (aw_fire && !b_fire) b_wait <= b_wait + 1'b1;
            else if (b_fire && !aw_fire) b_wait <= b_wait - 1'b1;
            if (b_fire && m_axi_bresp[1]) err_resp <= 1'b1;
            if (w_fire) bytes <= bytes + BYTES[LEN_W-1:0];
            if (start && !busy) begin
                err_resp <= 1'b0;
                err_overflow <= 1'b0;
                bytes <= {LEN_W{1'b0}};
                got_last <= 1'b0;
                m_axi_awaddr <= desc_addr;
                space <= desc_len[LEN_W-1:BSH];
                if (desc_addr[BSH-1:0] != 0 || desc_len[BSH-1:0] != 0 || desc_len[LEN_W-1:BSH] == 0) begin
                    err_desc <= 1'b1;
                    done <= 1'b1;
                end else begin
                    err_desc <= 1'b0;
                    busy <= 1'b1;
                    f_state <= F_CALC;
                end
            end
            case (f_state)
                F_CALC: begin   // the next burst's bound (the page's upper bits step here after a carry)
                    if (page_carry) m_axi_awaddr[ADDR_W-1:PAGE] <= m_axi_awaddr[ADDR_W-1:PAGE] + 1'b1;
                    page_carry <= 1'b0;
                    bound <= space_short ? space[BB:0] : to_boundary;
                    if (space == 0) begin
                        drop <= 1'b1;
                        f_state <= F_DROP;
                    end else f_state <= F_WAIT;
                end
                F_WAIT: if (got_last && fill == 0) f_state <= F_FINISH;
                    else if (enough || got_last) begin
                        m_axi_awlen <= len9[7:0] - 8'd1;
                        m_axi_awlen_beats <= issue_len;
                        m_axi_awvalid <= 1'b1;
                        m_axi_wvalid <= 1'b1;
                        w_left <= issue_len;
                        f_state <= F_XFER;
                    end
                F_XFER: begin
                    if (aw_fire) m_axi_awvalid <= 1'b0;
                    if (w_fire) begin
                        w_left <= w_left - 1'b1;
                        if (m_axi_wlast) m_axi_wvalid <= 1'b0;
                    end
                    if ((!m_axi_awvalid || aw_fire) && (!m_axi_wvalid || (w_fire && m_axi_wlast))) begin
                        m_axi_awaddr[PAGE-1:0] <= low_sum[PAGE-1:0];
                        page_carry <= low_sum[PAGE];
                        space <= space - {{(BEAT_W - BB - 1){1'b0}}, m_axi_awlen_beats};
                        f_state <= F_CALC;
                    end
                end
                F_DROP: begin
                    if (pop) err_overflow <= 1'b1;
                    if (got_last && empty_next) begin
                        drop <= 1'b0;
                        f_state <= F_FINISH;
                    end
                end
                F_FINISH: if (b_wait == 0 && !aw_fire) begin
                    busy <= 1'b0;
                    done <= 1'b1;
                    f_state <= F_IDLE;
                end
                default: ;
            endcase
        end
    end
endmodule
